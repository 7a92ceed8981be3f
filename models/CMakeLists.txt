# sed_models: the paper's four classifiers in LibTorch, their training loop, calibration and
# TorchScript export. Receives tensors; windows and normalisation come from sed_features' pipeline;
# the exported file is read back by sed_torchscript (sedmon/model_file.h names its metadata).
# sedmon/model.h and sedmon/hyper_params.h need no LibTorch headers (at::Tensor is only declared);
# sedmon/dataset.h, networks.h and torchscript_export.h do.
sed_library(sed_models calibration.cc fit.cc fused_rnn.cc hyper_params.cc inference.cc logreg_dual.cc metrics.cc networks.cc torchscript_export.cc)
# torchscript_export.h includes sedmon/model_file.h (the metadata's names): sed_torchscript, not
# the other way round.
target_link_libraries(sed_models PUBLIC sed_features sed_kernel sed_torchscript torch
                                        nlohmann_json::nlohmann_json)
sed_torch_pch(sed_models)
