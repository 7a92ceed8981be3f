#pragma once
// What the numeric runtime really is at run time: which BLAS LibTorch ended up with (on Debian,
// whatever the libblas.so.3 alternative points at), how many threads it uses, and the LibTorch
// version. The reference BLAS makes LSTM training about 8x slower, so binaries warn about it.
// Thread-safety: DetectRuntime() may be called from any thread.

#include <string>

namespace sed {

enum class BlasKind { kUnknown, kOpenBlas, kMkl, kBlis, kAtlas, kReference };
const char* BlasKindName(BlasKind kind);

struct RuntimeInfo {
  BlasKind blas = BlasKind::kUnknown;
  std::string blas_library;  // resolved path of the loaded BLAS, or LibTorch's BLAS_INFO
  std::string blas_config;   // openblas_get_config() where available
  int blas_threads = 0;      // openblas_get_num_threads(), 0 when not known
  int torch_intra_threads = 0;
  int torch_interop_threads = 0;
  std::string torch_version;
  std::string cell_kernel;  // the build of sedmon/cell_kernel.h in use: "avx2+fma" or "generic"
};

RuntimeInfo DetectRuntime();

// One line for logs, e.g. "LibTorch 1.13.1, BLAS openblas (.../libblas.so.3, 2 threads), 2
// intra-op".
std::string DescribeRuntime(const RuntimeInfo& info);

// LibTorch's intra-op thread count for this process (torch::set_num_threads), for binaries that
// must not include LibTorch: the daemon scores a batch of one, where threads only cost.
void SetTorchIntraOpThreads(int threads);

// Logs DescribeRuntime() to stderr, and a loud warning when the BLAS is the reference one.
void LogRuntime();

}  // namespace sed
