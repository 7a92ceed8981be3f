# Tools that are not part of the product's two binaries: replayer, benchmarks, soak. Their shared
# pieces: sed_daemon_process, a sed_daemon child process (spawn, port from its log, /proc figures),
# small on purpose because the end-to-end and fault tests (tests/infer/daemon_*_test.cc) link it too;
# and sed_tools, sed_bench's fleet, saturation and soak parts (simulated robots on Boost.Asio;
# bench_fleet.h) and the training-epoch benchmark against Python PyTorch (bench_train.h, part d).
# Each binary links what it uses and no more: sed_replay is a robot (client + corpus reader), with
# neither LibTorch nor OpenCV.
add_library(sed_daemon_process STATIC ${CMAKE_CURRENT_SOURCE_DIR}/daemon_process.cc)
target_link_libraries(sed_daemon_process PUBLIC sed_base)
add_library(sed_tools STATIC ${CMAKE_CURRENT_SOURCE_DIR}/bench_fleet.cc
                             ${CMAKE_CURRENT_SOURCE_DIR}/bench_observers.cc
                             ${CMAKE_CURRENT_SOURCE_DIR}/bench_train.cc)
target_link_libraries(sed_tools PUBLIC sed_base sed_daemon_process sed_client
  PRIVATE sed_wire sed_models Boost::headers Threads::Threads)

add_executable(sed_replay sed_replay_main.cc)
target_link_libraries(sed_replay PRIVATE sed_client sed_corpus sed_cli)
add_executable(sed_bench sed_bench_main.cc)
target_link_libraries(sed_bench PRIVATE sed_tools sed_models sed_scoring sed_cli)
add_executable(bench_train bench_train_main.cc)
target_link_libraries(bench_train PRIVATE sed_tools sed_cli)
add_executable(bench_ingest bench_ingest_main.cc)
target_link_libraries(bench_ingest PRIVATE sed_corpus sed_cli)

# sed_bench (b, c) runs the daemon next to it (build/infer/sed_daemon).
add_dependencies(sed_bench sed_daemon)
foreach(t sed_bench bench_train)
  target_compile_definitions(${t} PRIVATE SED_SOURCE_ROOT="${SED_SOURCE_ROOT}")
endforeach()

# sed_stream, the live bridge: sed_live holds its pieces (following a growing file, tool CSV rows
# by schema column name, the merge rule) and the loop that joins them to the client (live_bridge.h,
# clock and connection injected, so tested without a daemon); the binary is its flags. Nothing of
# training, LibTorch or OpenCV.
add_library(sed_live STATIC ${CMAKE_CURRENT_SOURCE_DIR}/follow_file.cc
                            ${CMAKE_CURRENT_SOURCE_DIR}/csv_rows.cc
                            ${CMAKE_CURRENT_SOURCE_DIR}/stream_merger.cc
                            ${CMAKE_CURRENT_SOURCE_DIR}/live_bridge.cc)
target_include_directories(sed_live PUBLIC ${SED_SOURCE_ROOT})
target_link_libraries(sed_live PUBLIC sed_base sed_proto sed_client)
add_executable(sed_stream sed_stream_main.cc)
target_link_libraries(sed_stream PRIVATE sed_live sed_client sed_cli)

# Installed (and packaged, tools/packaging): the robot-side tools and the benchmark. bench_train
# and bench_ingest stay in the build: they compare against a script of the source tree.
include(GNUInstallDirs)
install(TARGETS sed_replay sed_stream sed_bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        COMPONENT tools)
