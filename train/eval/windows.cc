#include "sedmon/windows.h"

#include <torch/torch.h>

#include <cmath>
#include <functional>

#include "sedmon/features.h"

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
  torch::Tensor x =
      torch::empty({static_cast<int64_t>(windows.size()), T, kNumBlockFeatures}, torch::kFloat32);
  float* out = x.data_ptr<float>();
  for (const WindowRef& w : windows) {
    const auto& blocks = corpus[w.interaction].blocks;
    out = CopyWindow(blocks.begin() + (w.end - T + 1), T, out);
  }
  return x;
}

torch::Tensor WindowLabels(const std::vector<WindowRef>& windows) {
  torch::Tensor y = torch::empty({static_cast<int64_t>(windows.size())}, torch::kInt64);
  auto* p = y.data_ptr<int64_t>();
  for (const WindowRef& w : windows) *p++ = w.label;
  return y;
}

Normalizer FitNormalizer(const std::vector<InteractionData>& corpus,
                         const std::vector<int>& interactions) {
  return Normalizer::Fit([&](const std::function<void(const Block&)>& visit) {
    for (int i : interactions) {
      const InteractionData& d = corpus[i];
      if (!d.has_labels) continue;  // training data are the usable blocks of labelled interactions
      for (size_t k = 0; k < d.blocks.size(); ++k) {
        if (d.labels.usable[k]) visit(d.blocks[k]);
      }
    }
  });
}

torch::Tensor Normalize(const Normalizer& normalizer, const torch::Tensor& x) {
  torch::Tensor out = x.to(torch::kFloat32).contiguous().clone();
  normalizer.Apply(out.data_ptr<float>(), static_cast<size_t>(out.numel()));
  return out;
}

}  // namespace sed
