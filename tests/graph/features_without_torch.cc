// Proof that sed_features, and sed_session with the scoring interface it needs, are torch-free:
// built only by the ctest graph.features_without_torch (tests/CMakeLists.txt), linking
// sed_features alone, or sed_session alone (SED_WITH_SESSION). LibTorch's C++ API header is
// reachable only through LibTorch's include path, so if any usage requirement of these targets (or
// of what they link) brought that path in, __has_include finds it and the build fails here; a
// torch symbol used by one of their sources would fail the link. The same file built against
// sed_torchscript with SED_EXPECT_TORCH must find the header: the check sees LibTorch when it is
// there.
#include "sedmon/block_integrator.h"
#include "sedmon/features.h"
#include "sedmon/window.h"
#if __has_include("sedmon/normalizer.h")
#include "sedmon/normalizer.h"
#endif
#if __has_include("sedmon/model_info.h")
#include "sedmon/model_info.h"
#endif

#include <cstdio>
#ifdef SED_WITH_SESSION
#include "sedmon/session.h"
#endif

#if defined(SED_EXPECT_TORCH) != __has_include(<torch/torch.h>)
#error "LibTorch's include path is visible where it must not be (or invisible where it must be)"
#endif

int main() {
  // One call into each pipeline source, so that the link needs their objects.
  const auto spec = sed::MakeWindowSpec(/*tau=*/5.0, /*eta=*/2.0);
  std::printf("sed_features without LibTorch: %zu block features, block of t=1.2 s is %lld, %s\n",
              sed::BlockFeatureNames().size(), static_cast<long long>(sed::BlockIndexOf(1.2)),
              spec.ok() ? "window ok" : spec.status().ToString().c_str());
#ifdef SED_WITH_SESSION
  // The session's state machine and the scoring interface under it.
  sed::v1::Welcome welcome;
  sed::FillSchema(sed::InputMapping::Default(), sed::DialogFeatures{}, &welcome);
  sed::Session session([] { return std::shared_ptr<const sed::ServedModel>(); },
                       sed::SessionOptions{});
  std::printf("sed_session without LibTorch: %d schema entries, scorer choice %s\n",
              welcome.schema_size(), sed::ParseScorerChoice("fast").ok() ? "ok" : "bad");
#endif
  return spec.ok() ? 0 : 1;
}
