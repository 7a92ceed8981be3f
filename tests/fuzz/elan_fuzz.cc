// libFuzzer target: train/corpus/include/sedmon/elan.h ParseElan on arbitrary text (EAF files). A
// document that parses must keep the header's promises: finite times with end >= start, each tier
// sorted by start, and an error always names its source.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "sedmon/elan.h"

namespace {

[[noreturn]] void Broken(const char* what) {
  std::fprintf(stderr, "elan_fuzz: contract broken: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view xml(reinterpret_cast<const char*>(data), size);
  sed::StatusOr<sed::ElanDocument> doc = sed::ParseElan(xml, "fuzz.eaf");
  if (!doc.ok()) {
    if (doc.status().message().find("fuzz.eaf") == std::string::npos)
      Broken("an error that does not name its source");
    return 0;
  }
  for (const sed::ElanTier& tier : doc->tiers) {
    if (doc->FindTier(tier.id) == nullptr) Broken("FindTier misses a tier");
    double last_start = -INFINITY;
    for (const sed::ElanAnnotation& a : tier.annotations) {
      if (!std::isfinite(a.start) || !std::isfinite(a.end)) Broken("a time that is not finite");
      if (a.end < a.start) Broken("an annotation that ends before it starts");
      if (a.start < last_start) Broken("a tier not sorted by start");
      last_start = a.start;
    }
  }
  return 0;
}
