#pragma once
// Parsers of the three stream files of an interaction (docs/corpus.md, spec corpus_format.md):
// openface.csv (OpenFace 2.x FeatureExtraction), opensmile.csv (openSMILE LLD cCsvSink) and
// robot.csv (sedmon's NAOqi topics) into Samples in the stream's feature order
// (infer/features/include/sedmon/features.h). Parsers are pure and single-pass over the text (no
// per-row allocation); errors name
// "<source>:<line>", the column and the text found. Thread-safety: values and free functions.
//
// Common rules: columns are located by header name (order free, extra columns ignored, every
// column we use must be present, except openface.csv's value columns: see ParseOpenFaceCsv); fields
// are trimmed of spaces (OpenFace writes ", "); no quoting (none of these tools quotes); CRLF or
// LF, a final newline or not, a UTF-8 BOM are accepted; blank lines are skipped; every row must
// have as many fields as the header; timestamps must not decrease; numbers are decimal
// (std::from_chars), NaN / Inf / anything unparsable is an error. A row that breaks a rule is an
// error, or with BadRowPolicy::kSkip dropped and counted by sed_stream's rule (sedmon/bad_rows.h);
// a header that does is always an error.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/bad_rows.h"
#include "sedmon/face_rows.h"
#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

struct StreamFileStats {
  int64_t rows = 0;     // data rows read
  int64_t samples = 0;  // samples returned
  // Face rows that gave no sample, by reason. OpenFace: success 0 / another face_id than the one
  // read. Py-Feat (train/corpus/include/sedmon/pyfeat_csv.h): no face or FaceScore below the
  // threshold / a face the tracking rule did not keep.
  int64_t rows_no_face = 0;
  int64_t rows_other_face = 0;
  std::vector<std::string> used_columns;  // header names read: the timestamp, then feature order
  // Value columns the file does not have, and the raw features (RawFeatureNames) missing for the
  // whole file because of them or because the tool has no such output (Py-Feat: gaze, AU45).
  std::vector<std::string> missing_columns;
  std::vector<std::string> missing_features;
  // Rows dropped under BadRowPolicy::kSkip (not in `rows`), and the first and last as
  // "<file>:<line>: <what>".
  int64_t bad_rows = 0;
  std::string first_bad_row, last_bad_row;
  // Columns holding values outside their tool's documented range (DocumentedRanges), in header
  // order: the rows are read as they are (a note in `corpus check`), unless strict_ranges.
  struct OutOfRange {
    std::string column;
    std::string range;  // "0 to 5", "0 or 1"
    std::string tool;   // "OpenFace"
    int64_t count = 0;  // values outside it
    int first_line = 0;
  };
  std::vector<OutOfRange> out_of_range;
};

// What a tool's documentation says a column holds (docs/corpus.md, "Checks", the same table). A
// column matches `pattern` exactly or, when the pattern holds one '*', by the text before and after
// it ("AU*_r" matches AU01_r). Every column of a stream file that matches is checked, the columns
// sedmon does not read included (AU*_c, confidence): a value outside says the file is not what
// the tool writes (a rescaled export, columns shifted by an edit).
struct DocumentedRange {
  StreamId stream;
  const char* pattern;
  double lo, hi;
  bool binary;       // 0 or 1 only
  const char* tool;  // for messages
};
const std::vector<DocumentedRange>& DocumentedRanges();
// The entry whose pattern matches `column` in files of `stream`, or nullptr.
const DocumentedRange* FindDocumentedRange(StreamId stream, std::string_view column);

// Which openSMILE columns give our 16 speech features (voicing_prob, f0, loudness, log_energy,
// mfcc1..mfcc12, in feature order). `log` takes ln(max(x, kLogFloor)).
struct OpenSmileMapping {
  static constexpr double kLogFloor = ::sed::kLogFloor;
  struct Entry {
    std::string column;
    bool log = false;
  };
  std::array<Entry, 16> entries;

  // voiceProb_sma, F0_sma, pcm_loudness_sma, pcm_LOGenergy_sma, mfcc_sma[1..12]: what the
  // synthetic corpus writes (openSMILE's MFCC12_E_D_A / prosody configs).
  static OpenSmileMapping Default();
  // "default" or "compare" (ComParE_2016 LLDs: voicingFinalUnclipped_sma, F0final_sma,
  // audspec_lengthL1norm_sma, log of pcm_RMSenergy_sma, mfcc_sma[1..12]).
  static StatusOr<OpenSmileMapping> Preset(std::string_view name);
  // A JSON object keyed by feature name ("f0", "mfcc3", ...); a value is a column name or
  // {"column": NAME, "transform": "log" | "none"}. Keys not given keep the default; unknown keys,
  // other types and other transforms are errors naming `source`.
  static StatusOr<OpenSmileMapping> FromJson(std::string_view json_text, const std::string& source);
  // Sets the 16 speech features' columns and transforms of *input.
  void ApplyTo(InputMapping* input) const;
};

// Each parser reads the stream's value columns named by `mapping` and turns every value into model
// space with mapping.ToModel, the function the daemon applies to what a robot sends: the default
// mapping gives the model's inputs; mapping.Untransformed() gives the tool's values as they are
// (what a robot sends; sed_replay, tools/replay).

// openface.csv -> openface samples (22 values: gaze_angle_x/y, pose_Ry/Rx/Rz, 17 AU*_r, the AUs
// divided by 5 by the default mapping). `timestamp` and `success` are required; a value column
// the header lacks (another tracker, or OpenFace run without gaze) is missing on every row and
// listed in stats->missing_columns / missing_features; a header with none of the 22 is an error.
// Only the rows of face `face` are samples (sedmon/face_rows.h: success not 0 and face_id equal to
// it; a file without face_id is face 0); rows with success 0 or another face_id give no sample and
// are counted. An empty value cell is a missing value; a row with every value empty is no sample.
// `stats` may be null.
// strict_ranges: a value outside its documented range (DocumentedRanges) makes its row bad (an
// error, or a dropped row under kSkip) instead of being counted in stats->out_of_range.
StatusOr<std::vector<Sample>> ParseOpenFaceCsv(
    std::string_view text, const std::string& source, StreamFileStats* stats,
    const InputMapping& mapping = InputMapping::Default(),
    BadRowPolicy bad_rows = BadRowPolicy::kFail, int face = kDefaultFaceId,
    bool strict_ranges = false);

// opensmile.csv (';'-separated, frameTime in seconds) -> opensmile samples (16 values).
StatusOr<std::vector<Sample>> ParseOpenSmileCsv(std::string_view text, const std::string& source,
                                                const InputMapping& mapping, StreamFileStats* stats,
                                                BadRowPolicy bad_rows = BadRowPolicy::kFail);
// The same with the default mapping's speech columns replaced by `mapping`'s.
StatusOr<std::vector<Sample>> ParseOpenSmileCsv(std::string_view text, const std::string& source,
                                                const OpenSmileMapping& mapping,
                                                StreamFileStats* stats);

// robot.csv -> robot samples (7 values). An empty cell is a missing value; a row with every value
// empty is no sample. engagement_zone must be an integer 0..3, looking_at_robot 0 or 1.
StatusOr<std::vector<Sample>> ParseRobotCsv(std::string_view text, const std::string& source,
                                            StreamFileStats* stats,
                                            const InputMapping& mapping = InputMapping::Default(),
                                            BadRowPolicy bad_rows = BadRowPolicy::kFail);

// The whole content of a file; the error names the path and the system's reason.
StatusOr<std::string> ReadWholeFile(const std::string& path);

}  // namespace sed
