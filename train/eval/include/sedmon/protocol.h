#pragma once
// Named protocols: the training settings `train_sed cv`, `sweep` and `fit` start from before their
// flags override them (`--protocol NAME`).
//   paper:  the most literal reading of the paper's section 5.3 and of the Keras 2.2 defaults it
//           relied on (early stopping on validation accuracy at its first decrease, keeping that
//           epoch's weights; RMSprop with Keras defaults; batch 32; 100 epochs; class weights; 10 %
//           validation; no calibration), with the reading of every choice the paper leaves open
//           that docs/models.md ("What the paper leaves open") gives with the paper's sentence.
//   sedmon: our defaults (patience 10 with the best epoch restored, sigmoid gates, ...), named
//           as ours.
// Thread-safety: values only.

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/hyper_params.h"
#include "sedmon/labels.h"
#include "sedmon/status.h"

namespace sed {

struct Protocol {
  std::string name;
  models::HyperParams hp;
  double validation_fraction = 0.1;  // of the training interactions, for early stopping
  std::string calibration = "platt";
  // Re-initialisations of a network whose validation scores collapse onto one p(SED) (cv.h,
  // CvOptions::restarts). 0 in both presets: the paper restarts nothing, and sedmon's published
  // runs did not either (turn it on with --restarts K).
  int restarts = 0;
  // Where a block's label is read (labels.h): a corpus option, but the window's label is part of
  // the protocol ("y = 1, SED perceived at time t - eta"); a --label-point flag overrides it.
  LabelPoint label_point = LabelPoint::kCentre;

  // {"name", "validation_fraction", "calibration", "restarts", "label_point",
  // "hyper_parameters"}: what reports record.
  nlohmann::json ToJson() const;
};

// "paper" or "sedmon"; InvalidArgument naming both otherwise.
StatusOr<Protocol> ProtocolPreset(std::string_view name);
std::vector<std::string> ProtocolNames();

}  // namespace sed
