#pragma once
// What the daemon serves from a model file: LoadServedModel reads an exported model, warms its
// TorchScript up and puts the chosen Scorer (sedmon/scorer.h) behind it. This header needs no
// LibTorch, so that the daemon's main and the server compile without it; the implementation is
// sed_torchscript's. Thread-safety: safe to call concurrently (each call loads its own module).

#include <memory>
#include <string>

#include "sedmon/scorer.h"
#include "sedmon/status.h"

namespace sed {

// The fast path is compared with TorchScript on kFastCheckWindows test windows (NaNs included,
// stateless and sliding) and refused when |dp| > kFastCheckTolerance anywhere.
constexpr double kFastCheckTolerance = 1e-5;
StatusOr<std::shared_ptr<const ServedModel>> LoadServedModel(
    const std::string& path, ScorerChoice choice = ScorerChoice::kAuto);

}  // namespace sed
