# libFuzzer targets (SED_FUZZ=ON, clang; docs/fuzzing.md, tools/fuzz.sh): one per parser or
# decoder, tests/fuzz/<name>_fuzz.cc with its seeds in corpus/<name>/ and an optional <name>.dict.
#
# The targets compile the pure sources they exercise themselves (the same files the libraries are
# built from, not copies) instead of linking sed_infer / sed_train: those link LibTorch and OpenCV,
# which would cost every fuzz process a second of start-up and instrument nothing we fuzz. The
# top-level CMakeLists.txt instruments everything in this build (fuzzer-no-link, ASan, UBSan).
set(SED_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

# The wire layer and the session's pipeline: Status, the feature schema, block integration,
# windows, the session, and the framing. infer/session.h reaches LibTorch's headers through
# scorer.h -> serving_model.h, so the headers (not the library) are needed.
add_library(sed_fuzz_infer STATIC
  ${SED_SOURCE_ROOT}/infer/status.cc ${SED_SOURCE_ROOT}/infer/features.cc
  ${SED_SOURCE_ROOT}/infer/block_integrator.cc ${SED_SOURCE_ROOT}/infer/window.cc
  ${SED_SOURCE_ROOT}/infer/version.cc ${SED_SOURCE_ROOT}/infer/session.cc
  ${SED_SOURCE_ROOT}/infer/frame_codec.cc)
target_include_directories(sed_fuzz_infer PUBLIC ${SED_SOURCE_ROOT})
target_include_directories(sed_fuzz_infer SYSTEM PUBLIC
  $<TARGET_PROPERTY:torch,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(sed_fuzz_infer PRIVATE SED_VERSION_STRING="${SED_VERSION}")
target_link_libraries(sed_fuzz_infer PUBLIC sed_proto nlohmann_json::nlohmann_json)

# The corpus parsers (train/stream_csv.cc, train/elan.cc).
add_library(sed_fuzz_train STATIC ${SED_SOURCE_ROOT}/train/stream_csv.cc
                                  ${SED_SOURCE_ROOT}/train/elan.cc)
target_link_libraries(sed_fuzz_train PUBLIC sed_fuzz_infer pugixml::pugixml)

# tools/fuzz.sh runs every tests/fuzz/<name>_fuzz.cc: a new target is a file here and a name below.
set(SED_FUZZ_TARGETS frame_codec session openface_csv opensmile_csv robot_csv elan)
add_custom_target(sed_fuzz)
foreach(name ${SED_FUZZ_TARGETS})
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  if(name MATCHES "_csv$|^elan$")
    target_link_libraries(${name}_fuzz PRIVATE sed_fuzz_train)
  else()
    target_link_libraries(${name}_fuzz PRIVATE sed_fuzz_infer)
  endif()
  add_dependencies(sed_fuzz ${name}_fuzz)
endforeach()
