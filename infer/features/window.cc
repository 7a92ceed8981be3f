#include "sedmon/window.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace sed {
namespace {

bool IsMultipleOfBlock(double x) {
  const double k = x / kBlockSeconds;
  return std::fabs(k - std::round(k)) < 1e-9;
}

}  // namespace

int WindowSpec::blocks() const { return static_cast<int>(std::lround(tau / kBlockSeconds)) + 1; }
int WindowSpec::eta_blocks() const { return static_cast<int>(std::lround(eta / kBlockSeconds)); }

Status WindowSpec::Validate() const {
  if (!(tau >= 0) || !(eta >= 0) || !IsMultipleOfBlock(tau) || !IsMultipleOfBlock(eta)) {
    return Status::InvalidArgument("tau and eta must be non-negative multiples of 0.5 s (got tau=" +
                                   std::to_string(tau) + ", eta=" + std::to_string(eta) + ")");
  }
  if (eta > tau) {
    return Status::InvalidArgument(
        "eta must not exceed tau (the labelled block t - eta must lie "
        "in the window); got tau=" +
        std::to_string(tau) + ", eta=" + std::to_string(eta));
  }
  return Status::Ok();
}

StatusOr<WindowSpec> MakeWindowSpec(double tau, double eta) {
  WindowSpec spec{tau, eta};
  SED_RETURN_IF_ERROR(spec.Validate());
  return spec;
}

bool WindowAssembler::Push(const Block& block) {
  blocks_.push_back(block);
  missing_.push_back(block.MissingFraction());
  while (static_cast<int>(blocks_.size()) > spec_.blocks()) {
    blocks_.pop_front();
    missing_.pop_front();
  }
  return static_cast<int>(blocks_.size()) == spec_.blocks();
}

void WindowAssembler::CopyWindow(float* out) const {
  sed::CopyWindow(blocks_.begin(), static_cast<int>(blocks_.size()), out);
}

double WindowAssembler::MissingFraction() const {
  if (blocks_.empty()) return 0.0;
  double missing = 0;  // the same sum, in the same order, as over the blocks' MissingFraction()
  for (double m : missing_) missing += m;
  return missing / static_cast<double>(blocks_.size());
}

WindowProvenance WindowAssembler::Provenance() const {
  return ProvenanceOf(blocks_.begin(), static_cast<int>(blocks_.size()));
}

void WindowAssembler::CountLate(int64_t index) {
  if (blocks_.empty()) return;
  const int64_t k = index - blocks_.front().index;
  if (k < 0 || k >= static_cast<int64_t>(blocks_.size())) return;
  Block& b = blocks_[static_cast<size_t>(k)];
  if (b.late < 65535) ++b.late;
}

}  // namespace sed
