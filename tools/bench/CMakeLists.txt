# sed_bench's parts behind one interface (bench_part.h), in two libraries so that LibTorch stays
# where it is used. sed_bench_fleet, without LibTorch: the fleet, saturation and scale-out (b, c, s:
# part_fleet.cc on bench_fleet.h's simulated robots on Boost.Asio), the soak (part_soak.cc) and
# observers (o: part_observers.cc on bench_observers.h, with the /metrics reader). sed_bench_parts,
# with LibTorch: the model (a, and the random model: part_model.cc), the training-epoch benchmark
# against Python PyTorch (d: bench_part.cc on bench_train.h) and the list of parts. The binaries:
# sed_bench (installed, packaged; its main includes no LibTorch header,
# tests/graph/torch_headers.cmake), bench_train and bench_ingest (build tree only: they compare
# against a script of the source tree).
sed_library(sed_bench_fleet bench_fleet.cc bench_observers.cc part_fleet.cc part_soak.cc
            part_observers.cc)
target_link_libraries(sed_bench_fleet PUBLIC sed_base sed_daemon_process sed_client
                      PRIVATE sed_wire Boost::headers Threads::Threads)
sed_library(sed_bench_parts bench_train.cc bench_part.cc part_model.cc part_pipeline.cc)
target_link_libraries(sed_bench_parts PUBLIC sed_bench_fleet
                      PRIVATE sed_models sed_torchscript sed_session sed_wire)
sed_torch_pch(sed_bench_parts)

sed_binary(sed_bench sed_bench_main.cc)
target_link_libraries(sed_bench PRIVATE sed_bench_parts sed_cli)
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
