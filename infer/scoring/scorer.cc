#include "sedmon/scorer.h"

namespace sed {

StatusOr<ScorerChoice> ParseScorerChoice(const std::string& name) {
  if (name == "auto") return ScorerChoice::kAuto;
  if (name == "fast") return ScorerChoice::kFast;
  if (name == "torchscript") return ScorerChoice::kTorchScript;
  return Status::InvalidArgument("scorer '" + name + "': expected auto, fast or torchscript");
}

}  // namespace sed
