# infer/: what runs on the robot's side of the wire and in the daemon, a folder per target
# (docs/architecture.md). In dependency order:
#   base        Status, the log, the version, the one atomic file writer: the standard library only
#   cli         what every binary's main() shares on its command line (exit codes, --version,
#               --json): CLI11
#   wire        framing, limits, the token file: what both ends of a connection share
#   client      the blocking client (TCP or TLS) and its reconnect backoff; installed as
#               sedmon::client for robot projects, with base, wire and proto
#   features    the feature schema and the ONE feature pipeline (blocks, windows): no LibTorch
#   kernel      the one float32 GRU / LSTM step and dense layer (training's fused layer, the fast
#               path), built for generic x86-64 and for AVX2 + FMA: Eigen only
#   scoring     ModelInfo, the Scorer interface and the Eigen fast path: no LibTorch
#   torchscript model files, the TorchScript scorer, LoadServedModel, runtime checks: LibTorch
#   session     the session state machine (no socket, no LibTorch)
#   server      connections, the server, HTTP, observers, TLS: the daemon's network side
#   daemon      sed_daemon's main
#   python      the Python client package `sedmon`
include(GNUInstallDirs)

# An installed library's public headers are installed as include/sedmon/*.h, with include/ as its
# include directory, so robot code includes them exactly as sedmon does ("sedmon/client.h"). An
# instrumented static library needs the sanitizer runtimes in whatever links it: the installed
# libraries say so in the exported package, so that a consumer of a SED_SANITIZE install links
# without undefined __asan_* symbols.
function(sed_installable target)
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${target} PUBLIC $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  if(SED_SANITIZE)
    target_link_options(${target} INTERFACE -fsanitize=address,undefined)
  endif()
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/sedmon
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT client)
endfunction()

foreach(folder base cli wire client features kernel scoring torchscript session server daemon python)
  add_subdirectory(${folder})
endforeach()
