#pragma once
// What `train_sed blocks` and `train_sed corpus check` produce from a loaded corpus: the per-block
// export researchers compare with their own tools, and the corpus statistics (docs/corpus.md).
// Thread-safety: pure functions.

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "sedmon/corpus.h"

namespace sed {

// CSV: interaction,t,usable,label_a1,label_a2,annotated,<96 features> (t = block start, seconds;
// each annotator's label, then `annotated`, the block's label from both, as predict's CSV names it;
// 0/1 or empty; features in shortest round-trip form, empty where missing).
void WriteBlocksCsv(const std::vector<InteractionData>& corpus, std::ostream& out);

struct CorpusStats {
  int interactions = 0, single_party = 0, multi_party = 0, labelled = 0;
  double duration_mean_s = 0, duration_sd_s = 0, hours = 0;
  double sed_segments_per_interaction = 0;  // annotator mean
  double sed_duration_mean_s = 0, sed_duration_sd_s = 0;
  double sed_fraction = 0;  // labelled SED blocks / labelled blocks (agreed)
  double usable_fraction = 0;
  double kappa = 0, kappa_merged = 0;  // Cohen's kappa on 500 ms blocks, before/after merge
  int64_t blocks = 0, usable_blocks = 0, labelled_blocks = 0;
  // Per stream: share of blocks (inside the interaction span) without any sample of the stream, and
  // share of missing block features of the stream.
  std::vector<std::string> stream_names;
  std::vector<double> stream_missing_blocks, stream_present_files;
  std::vector<std::string> notes;  // "<id>: <note>"
  // Face-file rows that gave no sample, by reason (docs/corpus.md: OpenFace success 0 / face_id
  // != 0; Py-Feat no face or FaceScore < 0.5 / not the tracked face), per interaction and summed,
  // and what each file was read as ("openface", "pyfeat").
  struct FaceRows {
    std::string id;
    std::string format;
    int64_t rows = 0, no_face = 0, other_face = 0;
  };
  std::vector<FaceRows> face_rows;  // interactions with a face file
  FaceRows face_rows_total;         // id and format empty
  int openface_files = 0, pyfeat_files = 0;
};

// REQUIRES: corpus loaded without merging gaps (options.labels.merge_short_gaps false); the merged
// kappa is recomputed here from the annotations.
CorpusStats ComputeCorpusStats(const std::vector<InteractionData>& corpus);
nlohmann::json CorpusStatsToJson(const CorpusStats& stats);
void PrintCorpusStats(const CorpusStats& stats, std::ostream& out);

}  // namespace sed
