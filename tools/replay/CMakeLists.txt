# sed_replay: a robot (client + corpus reader), with neither LibTorch nor OpenCV.
sed_binary(sed_replay sed_replay_main.cc)
target_link_libraries(sed_replay PRIVATE sed_client sed_corpus sed_cli)
install(TARGETS sed_replay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)
