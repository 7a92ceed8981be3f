# sed_daemon_process: a sed_daemon child process, for sed_bench and the end-to-end tests.
sed_library(sed_daemon_process daemon_process.cc)
target_link_libraries(sed_daemon_process PUBLIC sed_base)
