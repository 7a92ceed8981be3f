# sed_corpus: a corpus's files into blocks through sed_features' pipeline. No LibTorch, no OpenCV.
sed_library(sed_corpus stream_csv.cc pyfeat_csv.cc elan.cc labels.cc dialog.cc dialog_csv.cc corpus.cc
            corpus_report.cc corpus_provenance.cc)
target_link_libraries(sed_corpus PUBLIC sed_features nlohmann_json::nlohmann_json
                                 PRIVATE pugixml::pugixml Threads::Threads)
