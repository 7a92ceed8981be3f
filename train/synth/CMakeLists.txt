# sed_synth: the synthetic corpus (docs/synthetic.md), written as the tools' files.
sed_library(sed_synth synth.cc synth_streams.cc synth_writer.cc)
target_link_libraries(sed_synth PUBLIC sed_base PRIVATE Threads::Threads)
