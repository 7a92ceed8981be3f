#pragma once
// Which of the 96 block features cross-validation lets a model see (`cv --features`, `--streams`,
// `--report-streams`): an ablation for small studies, to ask which modality carries the signal or
// whether the variances only add parameters. A feature left out is set missing (NaN) in every block
// of a copy of the corpus, so the normaliser imputes it to 0 for training and test alike and the
// windows, labels and folds stay exactly those of the full run. A model trained that way still
// takes all 96 features, so a daemon serving it would read the left-out ones from the robot: the
// commands that write a servable model (fit, cv --export-folds) refuse a restricted set.
// Thread-safety: values and free functions.

#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

struct InteractionData;

struct FeatureSet {
  bool means_only = false;        // the 48 block means, not the variances
  std::vector<StreamId> streams;  // kAllStreams order; empty = every stream
  bool all() const;               // nothing left out
  // used[f] for each of the 96 block features, in model order.
  std::array<bool, kNumBlockFeatures> Used() const;
  int used_count() const;
  // "all 96", "means of openface, dialog (24 of 96)", ...
  std::string Describe() const;
  // {"values": "all" | "means", "streams": [names], "features_used": n}
  nlohmann::json ToJson() const;
};

// values: "all" or "means"; streams: "" (all) or comma-separated stream names ("openface,dialog").
// Errors name the flag, the value found and the choices.
StatusOr<FeatureSet> ParseFeatureSet(const std::string& values, const std::string& streams);

// The same set without `stream` (every stream when set.streams is empty), for --report-streams.
FeatureSet WithoutStream(const FeatureSet& set, StreamId stream);

// Sets every feature not in `set` to NaN in every block of *corpus.
void ApplyFeatureSet(const FeatureSet& set, std::vector<InteractionData>* corpus);

}  // namespace sed
