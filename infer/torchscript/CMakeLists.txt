# sed_torchscript: LibTorch behind sed_scoring's interface: model files (LoadModelFile), the
# TorchScript scorer, LoadServedModel (which checks the fast path against it) and the run-time
# checks (which BLAS, how many threads). Its headers model_loader.h and runtime_info.h need no
# LibTorch, so that the daemon's main and the server compile without it.
sed_library(sed_torchscript model_file.cc torchscript_scorer.cc model_loader.cc runtime_info.cc)
target_link_libraries(sed_torchscript PUBLIC sed_scoring torch Threads::Threads
                      PRIVATE ${CMAKE_DL_LIBS})
sed_torch_pch(sed_torchscript)
