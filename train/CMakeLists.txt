# train/ holds two libraries and train_sed's command line (docs/architecture.md):
#   sed_corpus  reading a corpus (OpenFace or Py-Feat, openSMILE, robot CSVs, ELAN), labels,
#               dialogue, corpus statistics, the synthetic corpus: no LibTorch, no OpenCV, so that
#               sed_replay and bench_ingest carry neither
#   sed_train   windows and normalisation into tensors, the evaluation protocol, fit, sweeps,
#               metrics, pictures; never the daemon (sed_server)
set(SED_TRAIN_DIR ${CMAKE_CURRENT_SOURCE_DIR})

add_library(sed_corpus STATIC
  ${SED_TRAIN_DIR}/stream_csv.cc ${SED_TRAIN_DIR}/pyfeat_csv.cc ${SED_TRAIN_DIR}/elan.cc
  ${SED_TRAIN_DIR}/labels.cc ${SED_TRAIN_DIR}/dialog.cc ${SED_TRAIN_DIR}/corpus.cc
  ${SED_TRAIN_DIR}/corpus_report.cc
  ${SED_TRAIN_DIR}/synth.cc ${SED_TRAIN_DIR}/synth_streams.cc ${SED_TRAIN_DIR}/synth_writer.cc)
target_link_libraries(sed_corpus
  PUBLIC sed_features nlohmann_json::nlohmann_json
  PRIVATE pugixml::pugixml Threads::Threads)

add_library(sed_train STATIC
  ${SED_TRAIN_DIR}/windows.cc ${SED_TRAIN_DIR}/cv.cc ${SED_TRAIN_DIR}/fit.cc
  ${SED_TRAIN_DIR}/protocol.cc
  ${SED_TRAIN_DIR}/sweep.cc ${SED_TRAIN_DIR}/metrics.cc ${SED_TRAIN_DIR}/plots.cc
  ${SED_TRAIN_DIR}/baselines.cc ${SED_TRAIN_DIR}/bootstrap.cc ${SED_TRAIN_DIR}/feature_set.cc
  ${SED_TRAIN_DIR}/progress.cc)
target_link_libraries(sed_train
  PUBLIC sed_corpus sed_models sed_scoring
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(sed_train SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

add_executable(train_sed train_sed_main.cc
  ${SED_TRAIN_DIR}/cli_blocks.cc ${SED_TRAIN_DIR}/cli_corpus.cc ${SED_TRAIN_DIR}/cli_corpus_check.cc
  ${SED_TRAIN_DIR}/cli_cv.cc ${SED_TRAIN_DIR}/cli_eaf.cc ${SED_TRAIN_DIR}/cli_fit.cc
  ${SED_TRAIN_DIR}/cli_info.cc ${SED_TRAIN_DIR}/cli_sweep.cc)
target_link_libraries(train_sed PRIVATE sed_train sed_cli)

include(GNUInstallDirs)
install(TARGETS train_sed RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT train)
