# sed_infer: the runtime a robot-facing process needs: status, feature schema, the one feature
# pipeline (blocks, normalisation, windows), model runtimes and the daemon's server.
# sed_client: the wire layer (framing, limits), the token file and the blocking client (TCP or TLS);
# depends only on sed_proto, Boost and OpenSSL, and is what robot projects link (find_package(sedmon),
# sedmon::sed_client).
set(SED_CLIENT_SRCS ${CMAKE_CURRENT_SOURCE_DIR}/frame_codec.cc ${CMAKE_CURRENT_SOURCE_DIR}/client.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/token_file.cc)
set(SED_CLIENT_HDRS ${CMAKE_CURRENT_SOURCE_DIR}/frame_codec.h ${CMAKE_CURRENT_SOURCE_DIR}/client.h
    ${CMAKE_CURRENT_SOURCE_DIR}/limits.h ${CMAKE_CURRENT_SOURCE_DIR}/token_file.h)
add_library(sed_client STATIC ${SED_CLIENT_SRCS})
target_include_directories(sed_client PUBLIC
  $<BUILD_INTERFACE:${SED_SOURCE_ROOT}> $<INSTALL_INTERFACE:include>)
target_link_libraries(sed_client PUBLIC sed_proto Boost::headers Threads::Threads
  PRIVATE OpenSSL::SSL OpenSSL::Crypto)
set_target_properties(sed_client PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(SED_SANITIZE)
  # An instrumented static library needs the sanitizer runtimes in whatever links it: say so in the
  # exported package, so that a consumer of a SED_SANITIZE install links without undefined __asan_*.
  target_link_options(sed_client INTERFACE -fsanitize=address,undefined)
endif()

file(GLOB SED_INFER_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER SED_INFER_SRCS EXCLUDE REGEX "_main\\.cc$")
list(REMOVE_ITEM SED_INFER_SRCS ${SED_CLIENT_SRCS})
add_library(sed_infer STATIC ${SED_INFER_SRCS})
target_include_directories(sed_infer PUBLIC ${SED_SOURCE_ROOT})
target_compile_definitions(sed_infer PRIVATE SED_VERSION_STRING="${SED_VERSION}")
target_link_libraries(sed_infer
  PUBLIC sed_client sed_proto torch nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads
         OpenSSL::SSL OpenSSL::Crypto
  PRIVATE ${CMAKE_DL_LIBS})
target_include_directories(sed_infer SYSTEM PUBLIC ${Boost_INCLUDE_DIRS})

add_executable(sed_daemon sed_daemon_main.cc)
target_link_libraries(sed_daemon PRIVATE sed_infer CLI11::CLI11)

# Installation of the client: headers keep their repo-rooted paths (include/infer/client.h,
# include/proto/sed.pb.h), so robot code includes them exactly as sedmon does.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
# Component `client`: what a robot project needs; `daemon`: the server binary.
install(TARGETS sed_client sed_proto EXPORT sedmonTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT client)
install(FILES ${SED_CLIENT_HDRS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/infer COMPONENT client)
install(FILES ${CMAKE_BINARY_DIR}/proto/sed.pb.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/proto
        COMPONENT client)
install(FILES ${SED_SOURCE_ROOT}/proto/sed.proto DESTINATION ${CMAKE_INSTALL_DATADIR}/sedmon
        COMPONENT client)
install(TARGETS sed_daemon RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
install(EXPORT sedmonTargets NAMESPACE sedmon::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sedmon COMPONENT client)
configure_package_config_file(${CMAKE_CURRENT_SOURCE_DIR}/sedmonConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sedmonConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sedmon)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sedmonConfigVersion.cmake
  VERSION ${SED_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sedmonConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/sedmonConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sedmon COMPONENT client)
