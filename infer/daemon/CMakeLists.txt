# sed_daemon: its flags, then the server. sed_client for ParseHostPort (--listen has the client's
# host:port syntax); sed_torchscript for LoadServedModel and the run-time checks.
sed_binary(sed_daemon sed_daemon_main.cc)
target_link_libraries(sed_daemon PRIVATE sed_server sed_torchscript sed_client sed_cli)
install(TARGETS sed_daemon RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
