#pragma once
// A training or validation set as models::Train takes it: windows already imputed and normalised by
// the feature pipeline (sedmon/windows.h), and their labels. Needs LibTorch; sedmon/model.h only
// names it. Thread-safety: a plain value (tensors share storage on copy).

#include <torch/torch.h>

namespace sed::models {

struct Dataset {
  torch::Tensor x;  // [N, T, F] float32, imputed and normalised, no NaN (F = 96 in sedmon)
  torch::Tensor y;  // [N] int64 in {0 = engaged, 1 = SED}
};

}  // namespace sed::models
