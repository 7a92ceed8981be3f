# sed_kernel: the one float32 GRU / LSTM step and dense layer that the fused training layer and the
# daemon's fast path both run (sedmon/cell_kernel.h). Eigen only. On x86-64, a second build of the
# same source for AVX2 + FMA, chosen at run time from the CPU: the packaged binaries stay runnable on
# any x86-64 and use the vector units that the machine has.
sed_library(sed_kernel cell_kernel.cc cell_kernel_generic.cc)
target_link_libraries(sed_kernel PUBLIC sed_base PRIVATE Eigen3::Eigen)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(sed_kernel PRIVATE cell_kernel_avx2.cc)
  # No contraction beyond Eigen's own FMAs: the hard gate stays two roundings, as the module's.
  set_source_files_properties(cell_kernel_avx2.cc PROPERTIES
    COMPILE_OPTIONS "-mavx2;-mfma;-ffp-contract=off")
  set_source_files_properties(cell_kernel.cc PROPERTIES COMPILE_DEFINITIONS SED_KERNEL_HAS_AVX2)
endif()
