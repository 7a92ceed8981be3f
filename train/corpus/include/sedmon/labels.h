#pragma once
// Block labels by the UE-HRI rules (../shared/UE-HRI.md, "Their labelling"). Each annotator's label
// of block b is read at one point c of the block: its centre (b + 0.5) * kBlockSeconds by default,
// or its end (b + 1) * kBlockSeconds (LabelPoint::kEnd, the authors' code's reading):
//   - c outside every `Interaction` segment          -> not usable;
//   - c at or after the start of the annotator's first `BD` segment -> not usable;
//   - c inside a `TBD` segment                        -> not usable (cut out);
//     with TbdCut::kSpan also c inside [earliest TBD start, latest TBD end) over BOTH annotators
//     (the authors' code cuts that whole span, for both);
//   - c inside a `SED` or `EBD` segment               -> 1 (sign of engagement decrease);
//   - otherwise                                       -> 0 (engaged).
// Segments are half-open [start, end). A block is usable when it is usable for both annotators, and
// is labelled only where both give the same label. Optionally, an engaged gap shorter than
// `merge_gap_seconds` between two SED/EBD segments of one annotator is first merged into SED.
// docs/models.md, "What the paper leaves open", gives the paper's sentence and the alternatives.
// Thread-safety: pure functions.

#include <cstdint>
#include <string>
#include <vector>

#include "sedmon/status.h"

namespace sed {

struct Segment {
  double start = 0;  // seconds
  double end = 0;
  std::string value;
  int line = 0;  // line of the annotation in its source file, 0 if unknown
};

// The tiers of one annotator's ELAN file that sedmon uses.
struct Annotation {
  std::string source;                // file the segments were read from
  std::vector<Segment> interaction;  // Mono / Multi
  std::vector<Segment> engagement;   // SED / EBD / TBD / BD
  std::vector<Segment> turns;        // TurnTalk: Robot / User
  std::vector<Segment> utterances;   // Transcription (optional): the words, one per utterance
};

// Where in its 500 ms block an annotator's label is read.
enum class LabelPoint { kCentre, kEnd };
// What a TBD segment cuts out: its own blocks, or the span from the first TBD to the last.
enum class TbdCut { kSegment, kSpan };

struct LabelOptions {
  bool merge_short_gaps = false;
  double merge_gap_seconds = 1.0;
  LabelPoint point = LabelPoint::kCentre;
  TbdCut tbd_cut = TbdCut::kSegment;
};

// The time an interaction covers by its annotators (nullptr = absent): the union (from the earliest
// start to the latest end) of their Interaction segments, or, when neither has one, of every
// segment they annotated. False when there is no annotation or no segment.
bool AnnotatedExtent(const Annotation* a1, const Annotation* a2, double* begin, double* end);

// "centre" / "end" and "segment" / "span": the flags' and the reports' names.
const char* LabelPointName(LabelPoint p);
const char* TbdCutName(TbdCut c);
StatusOr<LabelPoint> ParseLabelPoint(const std::string& name);
StatusOr<TbdCut> ParseTbdCut(const std::string& name);

constexpr int8_t kNotUsable = -1;  // per-annotator value of a block that is not used
constexpr int8_t kNoLabel = -1;  // combined label where annotators disagree or a block is unusable

// Checks values and times of the tiers: known values (any text in Transcription), start < end, no
// two overlapping Engagement segments (a block inside both would be counted under two labels),
// except a TBD over a SED / EBD (AnnotationNotes); messages name the source, tier, segment and
// value, an overlap both segments' times and lines.
Status ValidateAnnotation(const Annotation& annotation);

// What ValidateAnnotation accepts but a user should see, one line each, naming the file (its
// base name), the lines and the times: a TBD overlapping a SED or EBD (the overlap is cut out,
// TBD first), and two overlapping segments of one value in the Interaction or TurnTalk tier.
std::vector<std::string> AnnotationNotes(const Annotation& annotation);

// Engagement segments after the optional merge (SED/EBD gaps shorter than the limit become SED).
std::vector<Segment> MergedEngagement(const std::vector<Segment>& engagement,
                                      const LabelOptions& options);

// Per-annotator labels of blocks first_block .. first_block + count - 1: kNotUsable, 0 or 1.
// `other` is the other annotator's annotation (null when there is none): TbdCut::kSpan cuts the TBD
// span of both.
std::vector<int8_t> AnnotatorBlockLabels(const Annotation& annotation, const Annotation* other,
                                         int64_t first_block, int64_t count,
                                         const LabelOptions& options);

struct BlockLabels {
  std::vector<int8_t> a1, a2;   // per annotator: kNotUsable, 0, 1
  std::vector<uint8_t> usable;  // both annotators find the block usable
  std::vector<int8_t> label;    // 0 / 1 where usable and both agree, else kNoLabel
};
BlockLabels CombineLabels(std::vector<int8_t> a1, std::vector<int8_t> a2);

// Cohen's kappa of two binary labelings over the positions where both are >= 0. Returns NaN when
// there is no such position or when the chance agreement is 1.
struct KappaResult {
  double kappa = 0;
  int64_t n = 0;        // positions compared
  double observed = 0;  // observed agreement
  double expected = 0;  // chance agreement
};
KappaResult CohensKappa(const std::vector<int8_t>& a, const std::vector<int8_t>& b);

// Interaction kind from the Interaction tier: true when any segment is `Multi`.
bool IsMultiParty(const Annotation& annotation);

}  // namespace sed
