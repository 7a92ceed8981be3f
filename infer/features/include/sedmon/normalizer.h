#pragma once
// Imputation and z-scoring of the 96 block features, the step between the 500 ms blocks and the
// models: statistics fitted on training blocks only; a missing value (NaN) becomes the training
// mean, then every value becomes (x - mean) / stddev, in float32. What an imputer by the mean
// followed by a standard scaler gives; the standard deviation is that of the imputed data.
// The one implementation of that step: train/eval/include/sedmon/windows.h applies it to the
// training and validation windows, the exporter writes mean() and stddev() as the module's buffers
// (its TorchScript forward repeats exactly these float operations: where(isnan(x), mean, x), then
// (x - mean) / std), and the fast scorer (infer/scoring/include/sedmon/fast_scorer.h) normalises
// each block with Apply. Thread-safety: a value; every method is const after construction.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <vector>

#include "sedmon/block_integrator.h"
#include "sedmon/status.h"

namespace sed {

class Normalizer {
 public:
  // Visits each training block once per call of its argument (the fit makes two passes: mean, then
  // variance of the imputed data). A feature missing everywhere gets mean 0; a constant one
  // stddev 1 (below kMinVariance).
  using BlockVisitor = std::function<void(const std::function<void(const Block&)>&)>;
  static Normalizer Fit(const BlockVisitor& for_each_block);
  static constexpr double kMinVariance = 1e-12;

  // From statistics already fitted (a model file, a test). InvalidArgument unless there are 96 of
  // each, all finite, stddev > 0.
  static StatusOr<Normalizer> FromStatistics(std::vector<double> mean, std::vector<double> stddev,
                                             int64_t blocks = 0);

  // x: n floats, a whole number of 96-feature rows (blocks, in model order), normalised in place.
  // REQUIRES: n % kNumBlockFeatures == 0.
  void Apply(float* x, size_t n) const;

  const std::vector<float>& mean() const { return mean_f_; }      // as applied (float32)
  const std::vector<float>& stddev() const { return stddev_f_; }  // as applied (float32)
  const std::vector<double>& mean64() const { return mean_; }     // as fitted
  const std::vector<double>& stddev64() const { return stddev_; }
  int64_t blocks() const { return blocks_; }  // blocks fitted on

  // {"mean": [96], "stddev": [96], "blocks", "features": [96 names]}
  nlohmann::json ToJson() const;
  static StatusOr<Normalizer> FromJson(const nlohmann::json& j);

 private:
  void Freeze();  // the float32 copies
  std::vector<double> mean_, stddev_;
  std::vector<float> mean_f_, stddev_f_;
  int64_t blocks_ = 0;
};

}  // namespace sed
