#pragma once
// Windows over integrated blocks (paper, section 5.4) as tensors, and the normaliser fitted on the
// training folds. For an observation window tau and a buffer eta (seconds, multiples of
// kBlockSeconds, tau >= eta), the window of block t holds blocks t - tau ... t (tau / 0.5 + 1
// blocks). A training window exists when all its blocks are usable and block t - eta has a label;
// it carries that label. A prediction window (offline predict, the daemon) needs only its blocks.
// Thread-safety: pure functions over immutable corpus data.

// at::Tensor declared only: the tensor functions are called from files that include LibTorch.
#include <ATen/core/ATen_fwd.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sedmon/corpus.h"
#include "sedmon/normalizer.h"
#include "sedmon/status.h"
#include "sedmon/window.h"

namespace sed {

// One window: interaction (index into the corpus vector) and position of its last block.
struct WindowRef {
  int interaction = 0;
  int end = 0;        // index into InteractionData::blocks of block t
  int8_t label = -1;  // label of block t - eta, or kNoLabel
};

// Training / evaluation windows of the given interactions.
std::vector<WindowRef> LabelledWindows(const std::vector<InteractionData>& corpus,
                                       const std::vector<int>& interactions,
                                       const WindowSpec& spec);
// Every full window of one interaction (label filled where block t - eta has one).
std::vector<WindowRef> AllWindows(const std::vector<InteractionData>& corpus, int interaction,
                                  const WindowSpec& spec);

// Raw windows [N, blocks, 96] float32, NaN where missing: what the exported model takes.
at::Tensor GatherWindows(const std::vector<InteractionData>& corpus,
                         const std::vector<WindowRef>& windows, const WindowSpec& spec);
at::Tensor WindowLabels(const std::vector<WindowRef>& windows);  // [N] int64

// The normaliser (infer/features/include/sedmon/normalizer.h) fitted on the usable blocks of the
// labelled interactions among `interactions` only (the training folds).
Normalizer FitNormalizer(const std::vector<InteractionData>& corpus,
                         const std::vector<int>& interactions);
// x: [..., 96] float32 raw windows with NaN -> the imputed, normalised copy (Normalizer::Apply).
at::Tensor Normalize(const Normalizer& normalizer, const at::Tensor& x);

}  // namespace sed
