# sed_base: Status, the log, the version, the atomic file writer. The standard library only;
# installed with the client.
sed_library(sed_base status.cc log.cc version.cc atomic_file.cc)
sed_installable(sed_base)
target_compile_definitions(sed_base PRIVATE SED_VERSION_STRING="${SED_VERSION}")
set_target_properties(sed_base PROPERTIES EXPORT_NAME base)
