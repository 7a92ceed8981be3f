# sed_bench_parts: sed_bench's fleet, saturation and soak parts (simulated robots on Boost.Asio;
# bench_fleet.h), observers (part o) and the training-epoch benchmark against Python PyTorch
# (bench_train.h, part d). The binaries: sed_bench (installed, packaged), bench_train and
# bench_ingest (build tree only: they compare against a script of the source tree).
sed_library(sed_bench_parts bench_fleet.cc bench_observers.cc bench_train.cc)
target_link_libraries(sed_bench_parts PUBLIC sed_base sed_daemon_process sed_client
                      PRIVATE sed_wire sed_models Boost::headers Threads::Threads)
sed_torch_pch(sed_bench_parts)

sed_binary(sed_bench sed_bench_main.cc)
target_link_libraries(sed_bench PRIVATE sed_bench_parts sed_models sed_torchscript sed_cli)
sed_torch_pch(sed_bench)
sed_binary(bench_train bench_train_main.cc)
target_link_libraries(bench_train PRIVATE sed_bench_parts sed_cli)
sed_binary(bench_ingest bench_ingest_main.cc)
target_link_libraries(bench_ingest PRIVATE sed_corpus sed_synth sed_cli)

# sed_bench (b, c) runs the daemon next to it (build/bin/sed_daemon).
add_dependencies(sed_bench sed_daemon)
foreach(t sed_bench bench_train)
  target_compile_definitions(${t} PRIVATE SED_SOURCE_ROOT="${SED_SOURCE_ROOT}")
endforeach()
install(TARGETS sed_bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)
