# Tools that are not part of the product's two binaries: replayer, benchmarks, soak. Their shared
# pieces: sed_daemon_process, a sed_daemon child process (spawn, port from its log, /proc figures),
# small on purpose because the end-to-end and fault tests (tests/infer/daemon_*_test.cc) link it too;
# and sed_tools, sed_bench's fleet, saturation and soak parts (simulated robots on Boost.Asio;
# bench_fleet.h) and the training-epoch benchmark against Python PyTorch (bench_train.h, part d).
add_library(sed_daemon_process STATIC ${CMAKE_CURRENT_SOURCE_DIR}/daemon_process.cc)
target_link_libraries(sed_daemon_process PUBLIC sed_infer)
add_library(sed_tools STATIC ${CMAKE_CURRENT_SOURCE_DIR}/bench_fleet.cc
                             ${CMAKE_CURRENT_SOURCE_DIR}/bench_train.cc)
target_link_libraries(sed_tools PUBLIC sed_infer sed_daemon_process PRIVATE sed_models)

file(GLOB SED_TOOL_MAINS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_main.cc)
foreach(main ${SED_TOOL_MAINS})
  get_filename_component(name ${main} NAME_WE)
  string(REGEX REPLACE "_main$" "" name ${name})
  add_executable(${name} ${main})
  target_link_libraries(${name} PRIVATE sed_train sed_client CLI11::CLI11)
endforeach()
target_link_libraries(sed_bench PRIVATE sed_tools)
target_link_libraries(bench_train PRIVATE sed_tools)
# sed_bench (b, c) runs the daemon next to it (build/infer/sed_daemon).
add_dependencies(sed_bench sed_daemon)
foreach(t sed_bench bench_train)
  target_compile_definitions(${t} PRIVATE SED_SOURCE_ROOT="${SED_SOURCE_ROOT}")
endforeach()
