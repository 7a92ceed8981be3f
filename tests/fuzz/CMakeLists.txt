# libFuzzer targets (SED_FUZZ=ON, clang; docs/fuzzing.md, tools/fuzz.sh): one per parser or
# decoder, tests/fuzz/<name>_fuzz.cc with its seeds in corpus/<name>/ and an optional <name>.dict.
#
# Each target links the library that holds what it exercises, as any other user does: the wire
# decoder sed_wire, the session's state machine sed_session (no LibTorch), the corpus parsers sed_corpus (which
# carries neither LibTorch nor OpenCV). The top-level CMakeLists.txt instruments everything in this
# build (fuzzer-no-link, ASan, UBSan); only these targets link libFuzzer itself.
set(SED_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

# tools/fuzz.sh runs every tests/fuzz/<name>_fuzz.cc: a new target is a file here and a line below.
set(SED_FUZZ_LINK_frame_codec sed_wire)
set(SED_FUZZ_LINK_session sed_session)
set(SED_FUZZ_LINK_openface_csv sed_corpus)
set(SED_FUZZ_LINK_opensmile_csv sed_corpus)
set(SED_FUZZ_LINK_robot_csv sed_corpus)
set(SED_FUZZ_LINK_elan sed_corpus)
set(SED_FUZZ_LINK_pyfeat_csv sed_corpus)
set(SED_FUZZ_TARGETS frame_codec session openface_csv opensmile_csv robot_csv elan pyfeat_csv)
add_custom_target(sed_fuzz)
foreach(name ${SED_FUZZ_TARGETS})
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  # No target here links LibTorch: sed_session and its scoring interface are torch-free.
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name}_fuzz PRIVATE ${SED_FUZZ_LINK_${name}})
  # tests/infer/daemon_test_util.h (the session target's fake model), as the test binaries have it.
  target_include_directories(${name}_fuzz PRIVATE ${SED_SOURCE_ROOT})
  add_dependencies(sed_fuzz ${name}_fuzz)
endforeach()
