# sed_eval: windows into tensors, the protocol presets, cross-validation, fit, sweeps, baselines,
# bootstrap, metrics and pictures (OpenCV, private). Never sed_server.
sed_library(sed_eval windows.cc cv.cc fit.cc protocol.cc sweep.cc metrics.cc plots.cc
            baselines.cc bootstrap.cc feature_set.cc progress.cc)
target_link_libraries(sed_eval PUBLIC sed_corpus sed_models sed_torchscript
                               PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(sed_eval SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
sed_torch_pch(sed_eval)
