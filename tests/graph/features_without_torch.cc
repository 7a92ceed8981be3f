// Proof that sed_features is torch-free: built only by the ctest graph.features_without_torch
// (tests/CMakeLists.txt), linking sed_features and nothing else. LibTorch's C++ API header is
// reachable only through LibTorch's include path, so if any usage requirement of sed_features (or
// of what it links) brought that path in, __has_include finds it and the build fails here; a torch
// symbol used by a sed_features source would fail the link. The same file built against sed_scoring
// with SED_EXPECT_TORCH must find the header: the check sees LibTorch when it is there.
#include "infer/block_integrator.h"
#include "infer/features.h"
#include "infer/window.h"
#if __has_include("infer/normalizer.h")
#include "infer/normalizer.h"
#endif
#if __has_include("infer/model_info.h")
#include "infer/model_info.h"
#endif

#include <cstdio>

#if defined(SED_EXPECT_TORCH) != __has_include(<torch/torch.h>)
#error "LibTorch's include path is visible where it must not be (or invisible where it must be)"
#endif

int main() {
  // One call into each pipeline source, so that the link needs their objects.
  const auto spec = sed::MakeWindowSpec(/*tau=*/5.0, /*eta=*/2.0);
  std::printf("sed_features without LibTorch: %zu block features, block of t=1.2 s is %lld, %s\n",
              sed::BlockFeatureNames().size(), static_cast<long long>(sed::BlockIndexOf(1.2)),
              spec.ok() ? "window ok" : spec.status().ToString().c_str());
  return spec.ok() ? 0 : 1;
}
