# sed_synth: the synthetic corpus (docs/synthetic.md), written as the tools' files; its dialog.csv
# through sed_corpus's derivation (sedmon/dialog_csv.h), the one predict uses.
sed_library(sed_synth synth.cc synth_streams.cc synth_writer.cc)
target_link_libraries(sed_synth PUBLIC sed_base sed_features PRIVATE sed_corpus Threads::Threads)
