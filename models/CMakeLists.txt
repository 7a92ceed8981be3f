# sed_models: the paper's four classifiers in LibTorch and their TorchScript export.
file(GLOB SED_MODELS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(SED_MODELS_SRCS)
  add_library(sed_models STATIC ${SED_MODELS_SRCS})
  target_link_libraries(sed_models PUBLIC sed_infer)
else()
  add_library(sed_models INTERFACE)
  target_link_libraries(sed_models INTERFACE sed_infer)
endif()
