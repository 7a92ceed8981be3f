# sed_client: the blocking TCP/TLS client, the reconnecting client around it, its reconnect policy
# and its replay buffer, installed as sedmon::client (component `client`, with sed_wire, sed_base
# and sed_proto, and a CMake package).
sed_library(sed_client client.cc reconnect.cc reconnecting_client.cc replay_buffer.cc)
sed_installable(sed_client)
target_link_libraries(sed_client PUBLIC sed_wire Boost::headers Threads::Threads
  PRIVATE OpenSSL::SSL OpenSSL::Crypto)
set_target_properties(sed_client PROPERTIES EXPORT_NAME client)
# The same name for add_subdirectory(sedmon) users as for find_package(sedmon) users.
add_library(sedmon::client ALIAS sed_client)

include(CMakePackageConfigHelpers)
set_target_properties(sed_proto PROPERTIES EXPORT_NAME proto)
install(TARGETS sed_client sed_wire sed_base sed_proto EXPORT sedmonTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT client)
install(FILES ${CMAKE_BINARY_DIR}/proto/include/sedmon/sed.pb.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sedmon COMPONENT client)
install(FILES ${SED_SOURCE_ROOT}/proto/sed.proto DESTINATION ${CMAKE_INSTALL_DATADIR}/sedmon
        COMPONENT client)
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
