# sed_eval: windows into tensors, the protocol presets, cross-validation, fit, sweeps, baselines,
# bootstrap, metrics and pictures (OpenCV, private). Never sed_server.
sed_library(sed_eval windows.cc cv.cc fit.cc protocol.cc sweep.cc metrics.cc plots.cc
            baselines.cc bootstrap.cc feature_set.cc progress.cc run_info.cc)
target_link_libraries(sed_eval PUBLIC sed_corpus sed_models sed_torchscript
                               PRIVATE sed_commit opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(sed_eval SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
sed_torch_pch(sed_eval)

# sed_commit: the one generated source (SedmonCommit, sedmon/run_info.h), checked at every build and
# rewritten only when the commit or the tree's dirtiness changed: a new commit recompiles this file
# and relinks, nothing else.
set(SED_COMMIT_CC ${CMAKE_CURRENT_BINARY_DIR}/sedmon_commit.cc)
add_custom_target(sed_commit_check
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${SED_SOURCE_ROOT} -DOUT=${SED_COMMIT_CC}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/commit.cmake
  BYPRODUCTS ${SED_COMMIT_CC}
  COMMENT "sedmon commit" VERBATIM)
add_library(sed_commit STATIC ${SED_COMMIT_CC})
add_dependencies(sed_commit sed_commit_check)
