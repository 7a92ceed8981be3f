# sed_train: corpus ingestion (OpenFace, openSMILE, robot CSVs, ELAN), labels, the synthetic corpus,
# the evaluation protocol, sweeps and pictures; train_sed is its command line.
file(GLOB SED_TRAIN_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER SED_TRAIN_SRCS EXCLUDE REGEX "(_main|/cli_[^/]*)\\.cc$")
if(SED_TRAIN_SRCS)
  add_library(sed_train STATIC ${SED_TRAIN_SRCS})
  target_link_libraries(sed_train
    PUBLIC sed_models sed_infer pugixml::pugixml
    PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
  target_include_directories(sed_train SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
else()
  add_library(sed_train INTERFACE)
  target_link_libraries(sed_train INTERFACE sed_models sed_infer)
endif()

file(GLOB SED_TRAIN_CLI CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli_*.cc)
add_executable(train_sed train_sed_main.cc ${SED_TRAIN_CLI})
target_link_libraries(train_sed PRIVATE sed_train CLI11::CLI11)
