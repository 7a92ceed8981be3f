# sed_models: the paper's four classifiers in LibTorch, their training loop, calibration and
# TorchScript export. Receives tensors; windows and normalisation come from sed_features' pipeline;
# the exported file is read back by sed_scoring (infer/model_file.h names its metadata).
add_library(sed_models STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/fused_rnn.cc ${CMAKE_CURRENT_SOURCE_DIR}/hyper_params.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/model.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/networks.cc ${CMAKE_CURRENT_SOURCE_DIR}/torchscript_export.cc)
# torchscript_export.h includes infer/model_file.h (the metadata's names): sed_scoring, not the
# other way round.
target_link_libraries(sed_models PUBLIC sed_features sed_scoring torch nlohmann_json::nlohmann_json)
