// The kernel for any x86-64 (or other) CPU: compiled with the program's own flags.
#include <Eigen/Core>

#define SED_KERNEL_NS generic
#include "cell_kernel_impl.h"
