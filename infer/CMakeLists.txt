# sed_infer: the runtime a robot-facing process needs: status, feature schema, the one feature
# pipeline (blocks, normalisation, windows), model runtimes and the daemon's server.
file(GLOB SED_INFER_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER SED_INFER_SRCS EXCLUDE REGEX "_main\\.cc$")
add_library(sed_infer STATIC ${SED_INFER_SRCS})
target_include_directories(sed_infer PUBLIC ${SED_SOURCE_ROOT})
target_compile_definitions(sed_infer PRIVATE SED_VERSION_STRING="${SED_VERSION}")
target_link_libraries(sed_infer
  PUBLIC sed_proto torch nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads
  PRIVATE ${CMAKE_DL_LIBS})
target_include_directories(sed_infer SYSTEM PUBLIC ${Boost_INCLUDE_DIRS})

add_executable(sed_daemon sed_daemon_main.cc)
target_link_libraries(sed_daemon PRIVATE sed_infer CLI11::CLI11)
