#include "sedmon/runtime_info.h"

#include <ATen/Parallel.h>
#include <ATen/Version.h>
#include <dlfcn.h>
#include <link.h>
#include <torch/version.h>

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "sedmon/cell_kernel.h"

namespace sed {
namespace {

int CollectLoaded(struct dl_phdr_info* info, size_t /*size*/, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (info->dlpi_name == nullptr) return 0;
  const char* name = info->dlpi_name;
  if (std::strstr(name, "libblas.so") || std::strstr(name, "libopenblas") ||
      std::strstr(name, "libmkl_rt") || std::strstr(name, "libblis")) {
    char resolved[PATH_MAX];
    std::string path = realpath(name, resolved) ? resolved : name;
    if (out->empty() || std::strstr(name, "libblas.so")) *out = path;  // prefer the alternative
  }
  return 0;
}

BlasKind Classify(const std::string& path) {
  if (path.find("openblas") != std::string::npos) return BlasKind::kOpenBlas;
  if (path.find("mkl") != std::string::npos) return BlasKind::kMkl;
  if (path.find("blis") != std::string::npos) return BlasKind::kBlis;
  if (path.find("atlas") != std::string::npos) return BlasKind::kAtlas;
  if (path.find("/blas/") != std::string::npos) return BlasKind::kReference;
  return BlasKind::kUnknown;
}

}  // namespace

const char* BlasKindName(BlasKind kind) {
  switch (kind) {
    case BlasKind::kOpenBlas:
      return "openblas";
    case BlasKind::kMkl:
      return "mkl";
    case BlasKind::kBlis:
      return "blis";
    case BlasKind::kAtlas:
      return "atlas";
    case BlasKind::kReference:
      return "reference";
    case BlasKind::kUnknown:
      break;
  }
  return "unknown";
}

RuntimeInfo DetectRuntime() {
  RuntimeInfo info;
  dl_iterate_phdr(CollectLoaded, &info.blas_library);
  info.blas = Classify(info.blas_library);

  using ConfigFn = char* (*)();
  using ThreadsFn = int (*)();
  if (auto config = reinterpret_cast<ConfigFn>(dlsym(RTLD_DEFAULT, "openblas_get_config"))) {
    info.blas_config = config();
    if (info.blas == BlasKind::kUnknown) info.blas = BlasKind::kOpenBlas;
  }
  if (auto threads = reinterpret_cast<ThreadsFn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"))) {
    info.blas_threads = threads();
  }
  if (info.blas_library.empty()) {
    // Statically linked BLAS (e.g. a LibTorch built with MKL): ask LibTorch how it was built.
    const std::string config = at::show_config();
    const auto pos = config.find("BLAS_INFO=");
    if (pos != std::string::npos) {
      info.blas_library = config.substr(pos + 10, config.find_first_of(", \n", pos) - pos - 10);
      info.blas = Classify(info.blas_library);
    }
  }
  info.torch_intra_threads = at::get_num_threads();
  info.torch_interop_threads = at::get_num_interop_threads();
  info.torch_version = TORCH_VERSION;
  info.cell_kernel = kernel::Isa();
  return info;
}

std::string DescribeRuntime(const RuntimeInfo& info) {
  std::string s = "LibTorch " + info.torch_version + ", BLAS " + BlasKindName(info.blas);
  s += " (" + (info.blas_library.empty() ? std::string("not found") : info.blas_library);
  if (info.blas_threads > 0) s += ", " + std::to_string(info.blas_threads) + " threads";
  s += "), " + std::to_string(info.torch_intra_threads) + " intra-op / " +
       std::to_string(info.torch_interop_threads) + " inter-op threads, cell kernel " +
       info.cell_kernel;
  return s;
}

void LogRuntime() {
  const RuntimeInfo info = DetectRuntime();
  std::fprintf(stderr, "[sedmon] %s\n", DescribeRuntime(info).c_str());
  if (info.blas == BlasKind::kReference) {
    std::fprintf(stderr,
                 "[sedmon] WARNING: LibTorch is using the reference BLAS, which trains about 8x "
                 "slower.\n[sedmon] WARNING: fix: apt-get install libopenblas0-openmp (or "
                 "update-alternatives --config libblas.so.3-x86_64-linux-gnu)\n");
  }
}

void SetTorchIntraOpThreads(int threads) { at::set_num_threads(threads); }

}  // namespace sed
