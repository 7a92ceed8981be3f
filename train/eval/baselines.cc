#include "sedmon/baselines.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "sedmon/dataset.h"
#include "sedmon/features.h"
#include "sedmon/metrics.h"
#include "sedmon/model.h"

namespace sed {

const std::array<const char*, kNumBaselines> kBaselineNames = {"chance", "time", "best_feature",
                                                               "means_lr"};

namespace {

constexpr size_t kChunkWindows = 16384;  // bounds the raw windows held at once

// [N, 96] float32: each window's mean over its blocks of the imputed, normalised block features,
// gathered in chunks so that a full corpus's training windows are never held at once.
torch::Tensor WindowMeans(const std::vector<InteractionData>& corpus,
                          const std::vector<WindowRef>& windows, const WindowSpec& spec,
                          const Normalizer& stats) {
  std::vector<torch::Tensor> parts;
  for (size_t begin = 0; begin < windows.size(); begin += kChunkWindows) {
    const size_t end = std::min(windows.size(), begin + kChunkWindows);
    const std::vector<WindowRef> chunk(windows.begin() + static_cast<std::ptrdiff_t>(begin),
                                       windows.begin() + static_cast<std::ptrdiff_t>(end));
    parts.push_back(Normalize(stats, GatherWindows(corpus, chunk, spec)).mean(1));
  }
  return torch::cat(parts, 0).contiguous();
}

std::vector<float> Column(const torch::Tensor& m, int c) {
  torch::Tensor col = m.select(1, c).contiguous();
  return std::vector<float>(col.data_ptr<float>(), col.data_ptr<float>() + col.numel());
}

std::vector<float> Negated(std::vector<float> v) {
  for (float& x : v) x = -x;
  return v;
}

std::vector<int8_t> Labels(const std::vector<WindowRef>& w) {
  std::vector<int8_t> y;
  y.reserve(w.size());
  for (const WindowRef& r : w) y.push_back(r.label);
  return y;
}

// Seconds from the interaction's first block to the block that carries the window's label.
std::vector<float> SecondsSinceStart(const std::vector<InteractionData>& corpus,
                                     const std::vector<WindowRef>& w, const WindowSpec& spec) {
  std::vector<float> out;
  out.reserve(w.size());
  for (const WindowRef& r : w) {
    const auto& blocks = corpus[r.interaction].blocks;
    out.push_back(
        static_cast<float>(blocks[r.end - spec.eta_blocks()].start() - blocks.front().start()));
  }
  return out;
}

// Fixes a one-score baseline on the training windows: the direction with AUC >= 0.5 there, and
// the balanced-accuracy threshold in that direction. Scores are stored with the direction applied.
void ChooseDirection(const std::vector<float>& train_score, const std::vector<int8_t>& train_y,
                     BaselineFold* b) {
  const double auc = RocAuc(train_score, train_y);
  b->direction = std::isnan(auc) || auc >= 0.5 ? 1 : -1;
  b->train_auc = b->direction > 0 ? auc : 1.0 - auc;
  b->threshold =
      BestBalancedThreshold(b->direction > 0 ? train_score : Negated(train_score), train_y);
}

}  // namespace

double BestBalancedThreshold(const std::vector<float>& score, const std::vector<int8_t>& y) {
  std::vector<size_t> order(score.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return score[a] < score[b]; });
  double pos = 0, neg = 0;
  for (int8_t v : y) (v ? pos : neg) += 1;
  if (order.empty() || pos == 0 || neg == 0) return 0.5;
  // Threshold below everything: every window SED (recall 1, specificity 0).
  double best = 0.5, best_threshold = static_cast<double>(score[order.front()]) - 1.0;
  double neg_below = 0, pos_below = 0;
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j < order.size() && score[order[j]] == score[order[i]]) {
      (y[order[j]] ? pos_below : neg_below) += 1;
      ++j;
    }
    const double ba = 0.5 * (neg_below / neg + (pos - pos_below) / pos);
    if (ba > best) {
      best = ba;
      best_threshold =
          j < order.size()
              ? 0.5 * (static_cast<double>(score[order[i]]) + static_cast<double>(score[order[j]]))
              : static_cast<double>(score[order[i]]) + 1.0;
    }
    i = j;
  }
  return best_threshold;
}

StatusOr<std::vector<BaselineFold>> FoldBaselines(const std::vector<InteractionData>& corpus,
                                                  const std::vector<WindowRef>& train,
                                                  const std::vector<WindowRef>& test,
                                                  const Normalizer& stats, const WindowSpec& spec,
                                                  const BaselineOptions& options) {
  if (train.empty() || test.empty())
    return Status::InvalidArgument("baselines need training and test windows");
  const std::vector<int8_t> y_train = Labels(train);
  std::vector<BaselineFold> out(kNumBaselines);
  for (int k = 0; k < kNumBaselines; ++k) out[k].name = kBaselineNames[k];

  {  // chance
    BaselineFold& b = out[0];
    std::mt19937_64 rng(options.seed);
    b.test_p.reserve(test.size());
    for (size_t i = 0; i < test.size(); ++i)
      b.test_p.push_back(static_cast<float>(static_cast<double>(rng() >> 11) * 0x1.0p-53));
  }
  {  // time since the interaction started
    BaselineFold& b = out[1];
    b.feature = "seconds since start";
    ChooseDirection(SecondsSinceStart(corpus, train, spec), y_train, &b);
    b.test_p = SecondsSinceStart(corpus, test, spec);
    if (b.direction < 0) b.test_p = Negated(std::move(b.test_p));
  }
  try {
    const torch::Tensor m_train = WindowMeans(corpus, train, spec, stats);
    const torch::Tensor m_test = WindowMeans(corpus, test, spec, stats);
    {  // the best single feature, chosen on the training windows only
      BaselineFold& b = out[2];
      double best = -1;
      for (int c = 0; c < kNumBlockFeatures; ++c) {
        const double auc = RocAuc(Column(m_train, c), y_train);
        if (std::isnan(auc)) continue;
        const double strength = std::max(auc, 1.0 - auc);
        if (strength > best) {  // strict: ties keep the lower index
          best = strength;
          b.feature_index = c;
        }
      }
      if (b.feature_index < 0) b.feature_index = 0;
      b.feature = BlockFeatureNames()[b.feature_index];
      ChooseDirection(Column(m_train, b.feature_index), y_train, &b);
      b.test_p = Column(m_test, b.feature_index);
      if (b.direction < 0) b.test_p = Negated(std::move(b.test_p));
    }
    {  // logistic regression on the window means of the 48 block means
      BaselineFold& b = out[3];
      auto means_of_means = [](const torch::Tensor& m) {
        return m.narrow(1, 0, kNumRawFeatures).unsqueeze(1).contiguous();  // [N, 1, 48]
      };
      models::Dataset d{means_of_means(m_train),
                        torch::tensor(std::vector<int64_t>(y_train.begin(), y_train.end()))};
      models::HyperParams hp = options.lr;
      auto lr = models::Train(models::ModelKind::kLogReg, hp, d, d);
      if (!lr.ok()) return lr.status().WithContext("means_lr baseline");
      auto p = lr->TryPredictProba(means_of_means(m_test));
      if (!p.ok()) return p.status().WithContext("means_lr baseline");
      const torch::Tensor c = p->contiguous().to(torch::kFloat32);
      b.test_p.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
      b.threshold = lr->decision_threshold();
    }
  } catch (const c10::Error& e) {
    return Status::Internal(std::string("baselines: ") + e.what_without_backtrace());
  }
  return out;
}

}  // namespace sed
