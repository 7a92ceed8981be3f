# Tools that are not part of the product's two binaries: replayer, benchmarks (added by later issues).
# sed_bench's fleet and saturation parts (a daemon child process, simulated robots on Boost.Asio)
# are a library of their own: they need the wire layer and Status, not LibTorch's headers.
# The daemon child process (spawn, port from the log, /proc figures) is a smaller target still: the
# end-to-end and fault tests (tests/infer/daemon_*_test.cc) link it too.
add_library(sed_daemon_process STATIC ${CMAKE_CURRENT_SOURCE_DIR}/daemon_process.cc)
target_link_libraries(sed_daemon_process PUBLIC sed_infer)
add_library(sed_bench_fleet STATIC ${CMAKE_CURRENT_SOURCE_DIR}/bench_fleet.cc)
target_link_libraries(sed_bench_fleet PUBLIC sed_infer sed_daemon_process)

file(GLOB SED_TOOL_MAINS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_main.cc)
foreach(main ${SED_TOOL_MAINS})
  get_filename_component(name ${main} NAME_WE)
  string(REGEX REPLACE "_main$" "" name ${name})
  add_executable(${name} ${main})
  target_link_libraries(${name} PRIVATE sed_train sed_client CLI11::CLI11)
endforeach()
target_link_libraries(sed_bench PRIVATE sed_bench_fleet)
# sed_bench (b, c) runs the daemon next to it (build/infer/sed_daemon).
add_dependencies(sed_bench sed_daemon)
if(TARGET bench_train)
  target_compile_definitions(bench_train PRIVATE SED_SOURCE_ROOT="${SED_SOURCE_ROOT}")
endif()
