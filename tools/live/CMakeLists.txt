# sed_live: what sed_stream needs to follow a tool's growing files (follow_file, csv_rows,
# stream_merger) and the loop that joins them to the client (live_bridge.h, clock and connection
# injected, so tested without a daemon); sed_stream is its flags.
sed_library(sed_live follow_file.cc csv_rows.cc stream_merger.cc live_bridge.cc
            session_fanout.cc)
# sed_features for the one CSV lexer (sedmon/csv_lexer.h) the corpus readers use too.
target_link_libraries(sed_live PUBLIC sed_base sed_proto sed_client sed_features)
sed_binary(sed_stream sed_stream_main.cc)
target_link_libraries(sed_stream PRIVATE sed_live sed_client sed_cli)
install(TARGETS sed_stream RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)
