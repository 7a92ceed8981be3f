# tools/: the robot-side tools and the benchmarks, a folder per target (docs/architecture.md):
#   live            sed_live (following a tool's growing files, tool CSV rows by schema column name,
#                   the merge rule, the bridge loop) and sed_stream, its flags: nothing of training,
#                   LibTorch or OpenCV
#   replay          sed_replay: a corpus replayed to a daemon as a robot would (client + corpus
#                   reader, neither LibTorch nor OpenCV)
#   daemon_process  a sed_daemon child process (spawn, port from its log, /proc figures), small on
#                   purpose because the end-to-end and fault tests link it too
#   bench           sed_bench's parts (simulated robots on Boost.Asio, observers, the training
#                   epoch against Python PyTorch) and the benchmark binaries
# Scripts (demo.sh, test.sh, setup.sh, bench_pairs.sh, ...) stay beside them; packaging/ and
# haproxy/ hold the Debian package and the balancer's configuration.
foreach(folder live replay daemon_process bench)
  add_subdirectory(${folder})
endforeach()
