#pragma once
// A corpus on disk (docs/corpus.md): one folder per interaction holding openface.csv (OpenFace's
// or Py-Feat's output; pyfeat.csv is the other name accepted), opensmile.csv, robot.csv,
// annotator1.eaf, annotator2.eaf and optionally manifest.json. Loading
// an interaction parses every file that exists, merges the streams' samples in time order and runs
// them through the one feature pipeline (infer/features/include/sedmon/block_integrator.h); the
// labels come from both annotators (train/corpus/include/sedmon/labels.h). A missing file is not an
// error: its features are missing and the report says so. A file that exists but cannot be parsed
// is an error naming the file and line. Thread-safety: LoadCorpus runs interactions in parallel;
// the results are plain values.

#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sedmon/block_integrator.h"
#include "sedmon/labels.h"
#include "sedmon/pyfeat_csv.h"
#include "sedmon/status.h"
#include "sedmon/stream_csv.h"

namespace sed {

// What wrote an interaction's face file: kAuto reads the header (Py-Feat's has FaceScore and AU01
// but no AU01_r: LooksLikePyFeatCsv), the others force a parser.
enum class FaceFormat : uint8_t { kAuto, kOpenFace, kPyFeat };
// "auto", "openface", "pyfeat".
const char* FaceFormatName(FaceFormat f);
StatusOr<FaceFormat> ParseFaceFormat(const std::string& name);

struct CorpusOptions {
  std::string opensmile_mapping = "default";  // preset name or path of a JSON mapping file
  LabelOptions labels;
  // What the DIALOG values mean (train/corpus/dialog.h); a fitted model records it
  // (ModelInfo::dialog).
  DialogFeatures dialog = DialogFeatures::kTurnElapsed;
  int threads = 0;                   // 0 = hardware concurrency
  std::vector<std::string> only;     // load only these interaction ids (empty = all)
  std::vector<std::string> exclude;  // leave these out (e.g. an interaction to test a model on)
  bool labels_from_single_annotator = false;  // use one annotator's labels when the other is absent
  FaceFormat face_format = FaceFormat::kAuto;
  double pyfeat_fps = 0;  // Py-Feat files' frame rate; 0: derived from approx_time (pyfeat_csv.h)
  // Set: every stream file is read through this mapping instead (columns and transforms), and
  // opensmile_mapping and the manifests' mappings are ignored. sed_replay (tools/replay) sets the
  // model's columns with no transform, to send what the tools wrote, as a robot does.
  std::optional<InputMapping> raw_columns;
  // The blocks' span. kAnnotation (training, cv, corpus check): the annotated interaction
  // (AnnotatedExtent) and every sample, so that an annotated stretch with no sample at an edge is
  // missing blocks, as the same stretch in the middle is. kSamples: the first sample to the last,
  // what the daemon sees (train_sed predict, to give a robot's decisions).
  enum class Extent { kAnnotation, kSamples };
  Extent extent = Extent::kAnnotation;
  // What a bad row of openface.csv, opensmile.csv or robot.csv does (sedmon/bad_rows.h): an error
  // naming it (the default), or kSkip, sed_stream's rule (train_sed predict --skip-bad-rows):
  // dropped, counted in StreamReport::stats.bad_rows. Py-Feat's face files are always strict.
  BadRowPolicy bad_rows = BadRowPolicy::kFail;
  // The person read from a multi-face openface.csv (sedmon/face_rows.h; train_sed predict
  // --face-id, to reproduce a sed_stream --per-face session). Only OpenFace files have faces: a
  // face other than kDefaultFaceId with a Py-Feat file is an error.
  int face_id = kDefaultFaceId;
  // A value outside its tool's documented range (sedmon/stream_csv.h DocumentedRanges): a note by
  // default, an error naming its row when set (`corpus check --strict-ranges`).
  bool strict_ranges = false;
};

// How a corpus was read, as reports and model files record it ("data"): dialog_features,
// label_point, tbd_cut, merge_gaps, single_annotator, opensmile_mapping, face_format, pyfeat_fps
// (null: from approx_time).
nlohmann::json CorpusReadingJson(const CorpusOptions& options);

// The mapping of options.opensmile_mapping over the default (a relative JSON path is taken from the
// working directory): what a model fitted on this corpus records as its input (ModelInfo).
// Interactions whose manifest names another openSMILE mapping were read with that one.
StatusOr<InputMapping> CorpusInputMapping(const CorpusOptions& options);

// What was found for one stream of an interaction.
struct StreamReport {
  bool present = false;  // the file exists
  std::string file;
  StreamFileStats stats;
  int64_t samples = 0;  // samples that entered the pipeline
  // The face stream: what the file was read as (kOpenFace or kPyFeat; kAuto for other streams) and,
  // for Py-Feat, the frame rate used and whether approx_time gave it.
  FaceFormat face_format = FaceFormat::kAuto;
  double face_fps = 0;
  bool face_fps_from_approx_time = false;
};

struct InteractionData {
  std::string id;
  std::string dir;
  std::array<StreamReport, kNumStreams> streams;  // kAllStreams order
  std::array<std::optional<Annotation>, 2> annotators;
  bool multi_party = false;
  std::vector<Block> blocks;  // contiguous: blocks[k].index == blocks[0].index + k
  BlockLabels labels;         // parallel to blocks; empty vectors when there are no annotations
  bool has_labels = false;
  std::vector<std::string> notes;  // what was missing or unusual, for `corpus check`
  double duration() const;         // seconds covered by blocks
};

// The tiers sedmon uses, read from a parsed ELAN file: `Interaction` and `Engagement` are required
// (an error names the tiers found), `TurnTalk` and `Transcription` are optional. Values are checked
// (ValidateAnnotation). With `notes` non-null, what is accepted but unusual is appended there
// (AnnotationNotes, and the tiers sedmon does not read: "annotator1.eaf: tiers not read: ...").
struct ElanDocument;
StatusOr<Annotation> AnnotationFromElan(const ElanDocument& doc,
                                        std::vector<std::string>* notes = nullptr);

// The interaction folders of a corpus (sub-folders, sorted by name). Error when dir is not a folder
// or holds no interaction.
StatusOr<std::vector<std::string>> ListInteractions(const std::string& corpus_dir);

// The samples of one interaction, all streams merged and sorted by (t, stream): exactly what a
// robot would have streamed. Dialog samples come from annotator1's TurnTalk tier (annotator2's when
// the first file is absent; the report notes which).
struct InteractionSamples {
  std::vector<Sample> samples;
  InteractionData info;  // everything but blocks and labels
};
StatusOr<InteractionSamples> LoadInteractionSamples(const std::string& corpus_dir,
                                                    const std::string& id,
                                                    const CorpusOptions& options);

// Samples -> blocks -> labels for one interaction.
StatusOr<InteractionData> LoadInteraction(const std::string& corpus_dir, const std::string& id,
                                          const CorpusOptions& options);

// Loads every interaction (in parallel; results in name order). By default the first failing
// interaction's error is returned; with `errors` non-null, failing interactions are skipped and
// their errors appended there (for `corpus check`, which reports them all).
using ProgressFn = std::function<void(int done, int total)>;
StatusOr<std::vector<InteractionData>> LoadCorpus(const std::string& corpus_dir,
                                                  const CorpusOptions& options,
                                                  const ProgressFn& progress = nullptr,
                                                  std::vector<Status>* errors = nullptr);

}  // namespace sed
