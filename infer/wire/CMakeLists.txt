# sed_wire: framing, limits, the token file: what both ends of a connection share. Installed.
sed_library(sed_wire frame_codec.cc token_file.cc)
sed_installable(sed_wire)
target_link_libraries(sed_wire PUBLIC sed_proto sed_base)
set_target_properties(sed_wire PROPERTIES EXPORT_NAME wire)
