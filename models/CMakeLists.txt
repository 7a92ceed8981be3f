# sed_models: the paper's four classifiers in LibTorch, their training loop, calibration and
# TorchScript export. Receives tensors; windows and normalisation come from sed_infer's pipeline.
file(GLOB SED_MODELS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(SED_MODELS_SRCS)
  add_library(sed_models STATIC ${SED_MODELS_SRCS})
  target_link_libraries(sed_models PUBLIC sed_infer torch nlohmann_json::nlohmann_json)
else()
  add_library(sed_models INTERFACE)
  target_link_libraries(sed_models INTERFACE sed_infer)
endif()
