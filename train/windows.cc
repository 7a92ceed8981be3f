#include "train/windows.h"

#include <cmath>

#include "infer/features.h"

namespace sed {
std::vector<WindowRef> AllWindows(const std::vector<InteractionData>& corpus, int interaction,
                                  const WindowSpec& spec) {
  std::vector<WindowRef> out;
  const InteractionData& d = corpus[interaction];
  const int n = static_cast<int>(d.blocks.size());
  const int T = spec.blocks(), E = spec.eta_blocks();
  for (int end = T - 1; end < n; ++end) {
    WindowRef w{interaction, end, kNoLabel};
    if (d.has_labels) w.label = d.labels.label[end - E];
    out.push_back(w);
  }
  return out;
}

std::vector<WindowRef> LabelledWindows(const std::vector<InteractionData>& corpus,
                                       const std::vector<int>& interactions,
                                       const WindowSpec& spec) {
  std::vector<WindowRef> out;
  const int T = spec.blocks(), E = spec.eta_blocks();
  for (int i : interactions) {
    const InteractionData& d = corpus[i];
    if (!d.has_labels) continue;
    const int n = static_cast<int>(d.blocks.size());
    int run = 0;  // consecutive usable blocks ending at `end`
    for (int end = 0; end < n; ++end) {
      run = d.labels.usable[end] ? run + 1 : 0;
      if (run < T) continue;
      const int8_t label = d.labels.label[end - E];
      if (label == kNoLabel) continue;
      out.push_back({i, end, label});
    }
  }
  return out;
}

torch::Tensor GatherWindows(const std::vector<InteractionData>& corpus,
                            const std::vector<WindowRef>& windows, const WindowSpec& spec) {
  const int T = spec.blocks();
  torch::Tensor x = torch::empty({static_cast<int64_t>(windows.size()), T, kNumBlockFeatures},
                                 torch::kFloat32);
  float* out = x.data_ptr<float>();
  for (const WindowRef& w : windows) {
    const auto& blocks = corpus[w.interaction].blocks;
    for (int k = 0; k < T; ++k) {
      const Block& b = blocks[w.end - T + 1 + k];
      std::copy(b.features.begin(), b.features.end(), out);
      out += kNumBlockFeatures;
    }
  }
  return x;
}

torch::Tensor WindowLabels(const std::vector<WindowRef>& windows) {
  torch::Tensor y = torch::empty({static_cast<int64_t>(windows.size())}, torch::kInt64);
  auto* p = y.data_ptr<int64_t>();
  for (const WindowRef& w : windows) *p++ = w.label;
  return y;
}

FeatureStats FeatureStats::Fit(const std::vector<InteractionData>& corpus,
                               const std::vector<int>& interactions) {
  std::vector<double> sum(kNumBlockFeatures, 0.0);
  std::vector<int64_t> count(kNumBlockFeatures, 0);
  int64_t blocks = 0;
  auto for_each_block = [&](auto&& fn) {
    for (int i : interactions) {
      const InteractionData& d = corpus[i];
      for (size_t k = 0; k < d.blocks.size(); ++k) {
        // Training data are the usable blocks of labelled interactions.
        if (!d.has_labels || !d.labels.usable[k]) continue;
        fn(d.blocks[k]);
      }
    }
  };
  for_each_block([&](const Block& b) {
    ++blocks;
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      if (!std::isnan(b.features[f])) {
        sum[f] += b.features[f];
        ++count[f];
      }
    }
  });
  FeatureStats st;
  st.blocks = blocks;
  st.mean.assign(kNumBlockFeatures, 0.0);
  st.stddev.assign(kNumBlockFeatures, 1.0);
  for (int f = 0; f < kNumBlockFeatures; ++f) st.mean[f] = count[f] ? sum[f] / count[f] : 0.0;
  std::vector<double> ss(kNumBlockFeatures, 0.0);
  for_each_block([&](const Block& b) {
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      if (!std::isnan(b.features[f])) ss[f] += (b.features[f] - st.mean[f]) * (b.features[f] - st.mean[f]);
    }
  });
  for (int f = 0; f < kNumBlockFeatures; ++f) {
    // Imputed values sit at the mean and add nothing to the sum of squares, but count in N.
    const double var = blocks ? ss[f] / static_cast<double>(blocks) : 0.0;
    st.stddev[f] = var > 1e-12 ? std::sqrt(var) : 1.0;
  }
  return st;
}

torch::Tensor FeatureStats::Apply(const torch::Tensor& x) const {
  auto opts = torch::TensorOptions().dtype(torch::kFloat64);
  torch::Tensor m = torch::tensor(mean, opts).to(torch::kFloat32);
  torch::Tensor s = torch::tensor(stddev, opts).to(torch::kFloat32);
  torch::Tensor imputed = torch::where(torch::isnan(x), m.expand_as(x), x);
  return (imputed - m) / s;
}

nlohmann::json FeatureStats::ToJson() const {
  return {{"mean", mean}, {"stddev", stddev}, {"blocks", blocks}, {"features", BlockFeatureNames()}};
}

StatusOr<FeatureStats> FeatureStats::FromJson(const nlohmann::json& j) {
  FeatureStats st;
  if (!j.is_object() || !j.contains("mean") || !j.contains("stddev")) {
    return Status::InvalidArgument("feature statistics: expected an object with mean and stddev");
  }
  try {
    st.mean = j.at("mean").get<std::vector<double>>();
    st.stddev = j.at("stddev").get<std::vector<double>>();
    st.blocks = j.value("blocks", int64_t{0});
  } catch (const std::exception& e) {
    return Status::InvalidArgument(std::string("feature statistics: ") + e.what());
  }
  if (st.mean.size() != kNumBlockFeatures || st.stddev.size() != kNumBlockFeatures) {
    return Status::InvalidArgument("feature statistics: expected 96 means and 96 stddevs");
  }
  return st;
}

}  // namespace sed
