# sed_features: the feature schema and the ONE feature pipeline (stream transforms, blocks,
# windows, the normaliser) shared by training, prediction and the daemon, and the one CSV lexer of
# the tools' files and its bad-row rule (bad_rows.h), shared by the corpus readers and sed_stream.
# Never LibTorch.
sed_library(sed_features features.cc stream_transform.cc block_integrator.cc window.cc
            normalizer.cc csv_lexer.cc bad_rows.cc)
target_link_libraries(sed_features PUBLIC sed_base nlohmann_json::nlohmann_json)
# The block sums are the features' last bits, offline and online: no fused multiply-add in any
# build of them (block_integrator.cc's AVX2 clone must give the generic build's bits).
set_source_files_properties(block_integrator.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
