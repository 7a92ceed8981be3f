# infer/ holds seven libraries, one per concern, listed by hand so that a new file has to be placed
# in the graph on purpose (docs/architecture.md):
#   sed_base      Status, the log, the version, the one atomic file writer: the standard library only
#   sed_cli       what every binary's main() shares on its command line (exit codes, --version,
#                 --json): CLI11
#   sed_wire      framing, limits, the token file: what both ends of a connection share
#   sed_client    the blocking client (TCP or TLS) and its reconnect backoff; installed as
#                 sedmon::client for robot projects
#   sed_features  the feature schema and the ONE feature pipeline (blocks, windows): no LibTorch
#   sed_scoring   model files and the scorers (TorchScript, the Eigen fast path), runtime checks
#   sed_server    the daemon: session state machine, connections, server, TLS context
set(SED_INFER_DIR ${CMAKE_CURRENT_SOURCE_DIR})

# An instrumented static library needs the sanitizer runtimes in whatever links it: the libraries
# that are installed say so in the exported package, so that a consumer of a SED_SANITIZE install
# links without undefined __asan_* symbols.
function(sed_installable target)
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${SED_SOURCE_ROOT}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/sedmon>)
  if(SED_SANITIZE)
    target_link_options(${target} INTERFACE -fsanitize=address,undefined)
  endif()
endfunction()

include(GNUInstallDirs)

add_library(sed_base STATIC
  ${SED_INFER_DIR}/status.cc ${SED_INFER_DIR}/log.cc ${SED_INFER_DIR}/version.cc
  ${SED_INFER_DIR}/atomic_file.cc)
set(SED_BASE_HDRS ${SED_INFER_DIR}/status.h ${SED_INFER_DIR}/log.h ${SED_INFER_DIR}/version.h
    ${SED_INFER_DIR}/atomic_file.h)
sed_installable(sed_base)
target_compile_definitions(sed_base PRIVATE SED_VERSION_STRING="${SED_VERSION}")

# Not in sed_base: sed_base is installed with the client, and a robot project need not have CLI11.
add_library(sed_cli STATIC ${SED_INFER_DIR}/cli_main.cc)
target_link_libraries(sed_cli PUBLIC sed_base CLI11::CLI11 nlohmann_json::nlohmann_json)

add_library(sed_wire STATIC ${SED_INFER_DIR}/frame_codec.cc ${SED_INFER_DIR}/token_file.cc)
set(SED_WIRE_HDRS ${SED_INFER_DIR}/frame_codec.h ${SED_INFER_DIR}/token_file.h
    ${SED_INFER_DIR}/limits.h)
sed_installable(sed_wire)
target_link_libraries(sed_wire PUBLIC sed_proto sed_base)

add_library(sed_client STATIC ${SED_INFER_DIR}/client.cc ${SED_INFER_DIR}/reconnect.cc)
set(SED_CLIENT_HDRS ${SED_INFER_DIR}/client.h ${SED_INFER_DIR}/reconnect.h)
sed_installable(sed_client)
target_link_libraries(sed_client PUBLIC sed_wire Boost::headers Threads::Threads
  PRIVATE OpenSSL::SSL OpenSSL::Crypto)
set_target_properties(sed_client PROPERTIES EXPORT_NAME client)
# The same name for add_subdirectory(sedmon) users as for find_package(sedmon) users.
add_library(sedmon::client ALIAS sed_client)

set(SED_FEATURES_SRCS ${SED_INFER_DIR}/features.cc ${SED_INFER_DIR}/stream_transform.cc
    ${SED_INFER_DIR}/block_integrator.cc ${SED_INFER_DIR}/window.cc ${SED_INFER_DIR}/normalizer.cc)
add_library(sed_features STATIC ${SED_FEATURES_SRCS})
target_include_directories(sed_features PUBLIC ${SED_SOURCE_ROOT})
target_link_libraries(sed_features PUBLIC sed_base nlohmann_json::nlohmann_json)

add_library(sed_scoring STATIC
  ${SED_INFER_DIR}/model_info.cc ${SED_INFER_DIR}/model_file.cc ${SED_INFER_DIR}/scorer.cc
  ${SED_INFER_DIR}/fast_scorer.cc ${SED_INFER_DIR}/runtime_info.cc)
target_link_libraries(sed_scoring
  PUBLIC sed_features torch nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads
  PRIVATE ${CMAKE_DL_LIBS})

add_library(sed_server STATIC
  ${SED_INFER_DIR}/session.cc ${SED_INFER_DIR}/connection.cc ${SED_INFER_DIR}/server.cc
  ${SED_INFER_DIR}/http_endpoint.cc ${SED_INFER_DIR}/metrics_text.cc
  ${SED_INFER_DIR}/observer_hub.cc ${SED_INFER_DIR}/live_page.cc ${SED_INFER_DIR}/readiness.cc
  ${SED_INFER_DIR}/proxy_protocol.cc
  ${SED_INFER_DIR}/tls_context.cc)
# connection.h and tls_context.h name Asio's SSL stream: OpenSSL's headers are part of the API.
target_link_libraries(sed_server PUBLIC sed_scoring sed_wire Boost::headers Threads::Threads
                                        OpenSSL::SSL OpenSSL::Crypto PRIVATE PkgConfig::SYSTEMD)

add_executable(sed_daemon sed_daemon_main.cc)
# sed_client for ParseHostPort (--listen has the client's host:port syntax).
target_link_libraries(sed_daemon PRIVATE sed_server sed_client sed_cli)

# Installation of the client: headers keep their repo-rooted paths under include/sedmon/
# (include/sedmon/infer/client.h, include/sedmon/proto/sed.pb.h), and the targets' include
# directory is include/sedmon, so robot code includes them exactly as sedmon does
# ("infer/client.h") without claiming top-level names like <infer/...> in a shared prefix.
include(CMakePackageConfigHelpers)
set_target_properties(sed_base PROPERTIES EXPORT_NAME base)
set_target_properties(sed_wire PROPERTIES EXPORT_NAME wire)
set_target_properties(sed_proto PROPERTIES EXPORT_NAME proto)
# Component `client`: what a robot project needs; `daemon`: the server binary.
install(TARGETS sed_client sed_wire sed_base sed_proto EXPORT sedmonTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT client)
install(FILES ${SED_BASE_HDRS} ${SED_WIRE_HDRS} ${SED_CLIENT_HDRS}
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sedmon/infer COMPONENT client)
install(FILES ${CMAKE_BINARY_DIR}/proto/sed.pb.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sedmon/proto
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

# The Python client, the package `sedmon` (infer/python/sedmon/): its sources are copied at build
# time beside the generated sedmon/sed_pb2.py (proto/CMakeLists.txt), so that PYTHONPATH=build/python
# imports it as installed. Component `python`, in Debian's path for /usr/bin/python3.
file(GLOB SED_PYTHON_SRCS CONFIGURE_DEPENDS ${SED_INFER_DIR}/python/sedmon/*.py
     ${SED_INFER_DIR}/python/sedmon/py.typed)
set(SED_PYTHON_COPIES)
foreach(src ${SED_PYTHON_SRCS})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${SED_PYTHON_DIR}/sedmon/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${SED_PYTHON_DIR}/sedmon/${name}
    DEPENDS ${src})
  list(APPEND SED_PYTHON_COPIES ${SED_PYTHON_DIR}/sedmon/${name})
endforeach()
add_custom_target(sed_python ALL DEPENDS ${SED_PYTHON_COPIES})
add_dependencies(sed_python sed_proto_python)
install(DIRECTORY ${SED_PYTHON_DIR}/sedmon DESTINATION lib/python3/dist-packages COMPONENT python
        PATTERN __pycache__ EXCLUDE)
