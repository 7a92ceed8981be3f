cmake_minimum_required(VERSION 3.18)
project(sedmon VERSION 0.1.0 LANGUAGES CXX)

# sedmon: detection of signs of engagement decrease (SED) in human-robot interaction.
# A folder per target, dependencies pointing one way (docs/architecture.md has the picture):
#   infer/base <- infer/wire (+ proto) <- infer/client                (installed: sedmon::client)
#   infer/base <- infer/features <- train/corpus                      (no LibTorch, no OpenCV)
#   infer/features <- infer/scoring (Eigen, no LibTorch) <- infer/session <- infer/server
#   infer/scoring <- infer/torchscript (LibTorch) <- models <- train/eval <- train/cli (train_sed)
#   infer/server + infer/torchscript <- infer/daemon (sed_daemon)
#   infer/base <- infer/cli (CLI11: exit codes, --version, --json) <- every binary's main()
# Each target's own folder is its private include root and its include/ (when it has one) its
# public one: #include "sedmon/x.h" names a public header, a bare "x.h" a private one of the same
# target, which no other target can reach.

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

set(SED_SOURCE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(SED_VERSION ${PROJECT_VERSION})
# Every binary in one place: build/bin/sed_daemon, build/bin/train_sed, build/bin/sed_infer_tests.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(SED_BIN_DIR ${CMAKE_BINARY_DIR}/bin)

# sed_library(NAME SOURCES...): a static library of the calling folder, whose folder is its only
# private include root and whose include/ subfolder (if any) is its public one.
function(sed_library name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_include_directories(${name} PUBLIC
      $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  endif()
endfunction()
# sed_binary(NAME SOURCES...): an executable of the calling folder (private headers beside it).
function(sed_binary name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endfunction()
# Precompiled LibTorch headers, off by default: measured here (gcc 12, 2 cores, docs/performance.md
# "Build time"), the five they would serve cost more to build (178 CPU-s) than they save, 599.5 s
# against 530.6 s for a cold build. With -DSED_PCH=ON, a target with at least two sources that
# include LibTorch (directly or through sedmon's LibTorch headers) precompiles <torch/torch.h> for
# exactly those sources; a compiler or machine where that pays can turn it on.
option(SED_PCH "Precompile LibTorch's headers for the targets that include them" OFF)
set(SED_TORCH_INCLUDE_REGEX
    "^#include [<\"](torch/|ATen/|sedmon/(dataset|model_file|torchscript_scorer|torchscript_export)\\.h|networks\\.h|fused_rnn\\.h)")
function(sed_torch_pch target)
  if(NOT SED_PCH)
    return()
  endif()
  get_target_property(sources ${target} SOURCES)
  get_target_property(dir ${target} SOURCE_DIR)
  set(torch_sources)
  set(other_sources)
  foreach(src ${sources})
    if(NOT src MATCHES "\\.cc$")
      continue()
    endif()
    set(path ${src})
    if(NOT IS_ABSOLUTE ${path})
      set(path ${dir}/${src})
    endif()
    file(STRINGS ${path} hits REGEX "${SED_TORCH_INCLUDE_REGEX}")
    if(hits)
      list(APPEND torch_sources ${src})
    else()
      list(APPEND other_sources ${src})
    endif()
  endforeach()
  list(LENGTH torch_sources count)
  if(count LESS 2)
    return()
  endif()
  target_precompile_headers(${target} PRIVATE <torch/torch.h>)
  if(other_sources)
    set_source_files_properties(${other_sources} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  endif()
endfunction()

include(GNUInstallDirs)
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
