# train_sed: one file per subcommand group, none of which includes a LibTorch header.
sed_binary(train_sed train_sed_main.cc cli_blocks.cc cli_corpus.cc cli_corpus_check.cc cli_cv.cc
           cli_dialog_csv.cc cli_eaf.cc cli_fit.cc cli_info.cc cli_sweep.cc)
target_link_libraries(train_sed PRIVATE sed_eval sed_synth sed_cli)
install(TARGETS train_sed RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT train)
