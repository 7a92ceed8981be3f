# sed_session: one robot's session as a state machine (frames in, frames out, an injected clock):
# no socket and no LibTorch, so that it is tested and fuzzed on its own.
sed_library(sed_session session.cc samples_decoder.cc)
target_link_libraries(sed_session PUBLIC sed_scoring sed_wire)
