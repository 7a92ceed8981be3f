#include "sedmon/normalizer.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "sedmon/features.h"

namespace sed {

Normalizer Normalizer::Fit(const BlockVisitor& for_each_block) {
  std::vector<double> sum(kNumBlockFeatures, 0.0);
  std::vector<int64_t> count(kNumBlockFeatures, 0);
  int64_t blocks = 0;
  for_each_block([&](const Block& b) {
    ++blocks;
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      if (!std::isnan(b.features[f])) {
        sum[f] += b.features[f];
        ++count[f];
      }
    }
  });
  Normalizer n;
  n.blocks_ = blocks;
  n.mean_.assign(kNumBlockFeatures, 0.0);
  n.stddev_.assign(kNumBlockFeatures, 1.0);
  for (int f = 0; f < kNumBlockFeatures; ++f) n.mean_[f] = count[f] ? sum[f] / count[f] : 0.0;
  std::vector<double> ss(kNumBlockFeatures, 0.0);
  for_each_block([&](const Block& b) {
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      if (!std::isnan(b.features[f])) {
        const double d = b.features[f] - n.mean_[f];
        ss[f] += d * d;
      }
    }
  });
  for (int f = 0; f < kNumBlockFeatures; ++f) {
    // Imputed values sit at the mean and add nothing to the sum of squares, but count in N.
    const double var = blocks ? ss[f] / static_cast<double>(blocks) : 0.0;
    n.stddev_[f] = var > kMinVariance ? std::sqrt(var) : 1.0;
  }
  n.Freeze();
  return n;
}

StatusOr<Normalizer> Normalizer::FromStatistics(std::vector<double> mean,
                                                std::vector<double> stddev, int64_t blocks) {
  if (mean.size() != kNumBlockFeatures || stddev.size() != kNumBlockFeatures) {
    return Status::InvalidArgument(
        "normaliser: expected 96 means and 96 standard deviations, got " +
        std::to_string(mean.size()) + " and " + std::to_string(stddev.size()));
  }
  for (int f = 0; f < kNumBlockFeatures; ++f) {
    if (!std::isfinite(mean[f]) || !std::isfinite(stddev[f]) || !(stddev[f] > 0)) {
      return Status::InvalidArgument(
          "normaliser: feature " + std::to_string(f) + " (" + BlockFeatureNames()[f] +
          ") has mean " + std::to_string(mean[f]) + ", stddev " + std::to_string(stddev[f]) +
          ": expected finite values and stddev > 0");
    }
  }
  Normalizer n;
  n.mean_ = std::move(mean);
  n.stddev_ = std::move(stddev);
  n.blocks_ = blocks;
  n.Freeze();
  return n;
}

void Normalizer::Freeze() {
  mean_f_.assign(mean_.begin(), mean_.end());
  stddev_f_.assign(stddev_.begin(), stddev_.end());
}

void Normalizer::Apply(float* x, size_t n) const {
  const float* m = mean_f_.data();
  const float* s = stddev_f_.data();
  for (size_t row = 0; row + kNumBlockFeatures <= n; row += kNumBlockFeatures) {
    float* v = x + row;
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      // The module's two float operations, in its order: an imputed value becomes exactly 0.
      const float imputed = std::isnan(v[f]) ? m[f] : v[f];
      v[f] = (imputed - m[f]) / s[f];
    }
  }
}

nlohmann::json Normalizer::ToJson() const {
  return {
      {"mean", mean_}, {"stddev", stddev_}, {"blocks", blocks_}, {"features", BlockFeatureNames()}};
}

StatusOr<Normalizer> Normalizer::FromJson(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("mean") || !j.contains("stddev")) {
    return Status::InvalidArgument("normaliser: expected an object with mean and stddev");
  }
  std::vector<double> mean, stddev;
  int64_t blocks = 0;
  try {
    mean = j.at("mean").get<std::vector<double>>();
    stddev = j.at("stddev").get<std::vector<double>>();
    blocks = j.value("blocks", int64_t{0});
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(std::string("normaliser: ") + e.what());
  }
  if (j.contains("features") && j["features"] != nlohmann::json(BlockFeatureNames())) {
    return Status::InvalidArgument("normaliser: its feature names differ from this build's 96");
  }
  return FromStatistics(std::move(mean), std::move(stddev), blocks);
}

}  // namespace sed
