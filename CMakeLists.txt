cmake_minimum_required(VERSION 3.18)
project(sedmon VERSION 0.1.0 LANGUAGES CXX)

# sedmon: detection of signs of engagement decrease (SED) in human-robot interaction.
# Targets, one per concern, dependencies pointing one way (docs/architecture.md):
#   sed_base <- sed_wire (+ sed_proto) <- sed_client                      (installed: sedmon::client)
#   sed_base <- sed_features <- sed_corpus                                (no LibTorch, no OpenCV)
#   sed_features <- sed_scoring (LibTorch, Eigen) <- sed_models <- sed_train <- train_sed
#   sed_scoring + sed_wire <- sed_server <- sed_daemon      sed_client + sed_corpus <- sed_replay
#   sed_base <- sed_cli (CLI11: exit codes, --version, --json) <- every binary's main()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SED_BUILD_TESTS "Build the test suite" ON)
option(SED_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SED_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only; docs/fuzzing.md)" OFF)
if(SED_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SED_FUZZ=ON needs clang (libFuzzer is clang's), but the C++ compiler is "
    "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER}. Configure a separate build directory with "
    "CC=clang CXX=clang++ cmake -S . -B build-fuzz -DSED_FUZZ=ON, or run tools/fuzz.sh.")
endif()

include(third_party/dependencies.cmake)
if(SED_MISSING_DEPS)
  message(FATAL_ERROR "sedmon cannot be configured; missing dependencies:${SED_MISSING_DEPS}\n")
endif()

# LibTorch says which C++ ABI it was built with; everything we compile must agree.
set(CMAKE_CXX_FLAGS "${CMAKE_CXX_FLAGS} ${TORCH_CXX_FLAGS}")
add_compile_options(-Wall -Wextra)
if(SED_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SED_FUZZ)
  # Everything compiled in a fuzz build carries libFuzzer's coverage hooks and ASan + UBSan (UB is a
  # crash, not a message); only the targets of tests/fuzz link libFuzzer itself (-fsanitize=fuzzer).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Headers are included by folder: #include "infer/status.h".
set(SED_SOURCE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(SED_VERSION ${PROJECT_VERSION})

add_subdirectory(proto)
add_subdirectory(infer)
add_subdirectory(models)
add_subdirectory(train)
add_subdirectory(tools)
if(SED_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SED_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
# Last: the Debian package holds every install() component declared above (tools/packaging).
add_subdirectory(tools/packaging)
