// The kernel for CPUs with AVX2 and FMA, compiled with -mavx2 -mfma -ffp-contract=off (CMakeLists).
// Eigen is renamed for this file alone: its templates instantiated here hold AVX2 code, and under
// their usual names the linker could keep them for the generic build too (or the other way round).
// graph.kernel_isa_symbols checks that this object defines no shared symbol outside these names.
#define Eigen sed_eigen_avx2
#include <Eigen/Core>

#define SED_KERNEL_NS avx2
#include "cell_kernel_impl.h"
