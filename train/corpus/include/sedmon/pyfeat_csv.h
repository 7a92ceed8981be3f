#pragma once
// Py-Feat's Detector output (a Fex written with to_csv: one row per face found in a frame, a row of
// empty face cells for a frame without one) read as the openface stream: samples holding the 22
// values ParseOpenFaceCsv gives (train/corpus/include/sedmon/stream_csv.h), in feature order, for
// the one face per frame a tracking rule keeps. Pure: text in, samples out, no I/O; errors name
// "<source>:<line>", the column and the text found. Thread-safety: values and free functions. Every
// rule below is a choice, documented with what was verified and the alternatives in docs/corpus.md,
// "Py-Feat".
//
// Values (raw, then InputMapping::ToModel as for every stream):
//   gaze_yaw, gaze_pitch  missing on every row: Py-Feat's Detector CSV has no gaze (newer versions'
//                         optional gaze model is not read: no file of it seen)
//   head_yaw              kYawSign * Yaw, head_pitch kPitchSign * Pitch, head_roll kRollSign *
//   Roll;
//                         Py-Feat's degrees converted to radians
//   AU01 ... AU26         the 16 AUs Py-Feat shares with OpenFace: Py-Feat's probability p written
//                         as the OpenFace-scale value kOpenFaceAuScale * p, so that the model's
//                         input (intensity / 5) is p itself: a probability, not an intensity
//   AU45                  missing on every row (Py-Feat's AU43, eyes closed, is not AU45, blink)
// A value column the file lacks (Py-Feat run without a pose or AU model) is missing on every row
// (stats->missing_columns); an empty cell is a missing value; `nan` is an error.
//
// Faces: a row is a face when FaceScore >= kPyFeatMinFaceScore; an empty FaceScore (no face in the
// frame) or a lower one is counted in rows_no_face. Rows of one frame must be consecutive and
// frames must not decrease. The first frame with a face keeps its largest face (FaceRectWidth x
// FaceRectHeight; ties: the higher FaceScore). Each later frame keeps, among the faces whose
// rectangle centre lies within kMaxCentreShift x the last kept face's size (sqrt(width x height))
// of the last kept centre and whose size is within a factor kMaxSizeRatio of it, the nearest; the
// other faces are counted in rows_other_face, and a frame none passes gives no sample. When no face
// has been kept for more than kTrackLostSeconds, the next frame with a face starts afresh
// (largest).
//
// Time: t = frame / fps. fps is PyFeatOptions::fps when given (approx_time, when present, must then
// agree with it), else derived from approx_time (mm:ss, Py-Feat's int(frame / fps) seconds): the
// largest rate consistent with every row, exact for an integer rate; an error when the rows leave
// more than kMaxFpsUncertainty of relative doubt or there is no approx_time column.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"
#include "sedmon/stream_csv.h"

namespace sed {

// Py-Feat's own default face_detection_threshold (Detector.detect_video): files written with the
// default hold no lower score; a file written with a lower threshold has its weaker faces dropped.
constexpr double kPyFeatMinFaceScore = 0.5;
// The tracking gates, relative to the last kept face (docs/corpus.md: checked on both fixtures,
// where consecutive kept faces move by < 0.15 of their size and the other faces lie > 1.5 away).
constexpr double kMaxCentreShift = 0.5;
constexpr double kMaxSizeRatio = 1.5;
constexpr double kTrackLostSeconds = 1.0;
constexpr double kMaxFpsUncertainty = 0.02;
// OpenFace's AU intensity scale (0-5), which the default mapping divides by
// (infer/features/include/sedmon/features.h).
constexpr double kOpenFaceAuScale = 5.0;
// Py-Feat's Euler angles to OpenFace's (pose_Rx pitch, pose_Ry yaw, pose_Rz roll; radians, camera
// coordinates x right, y down, z forward, R = Rx * Ry * Rz). Derived from both projects' code
// (Py-Feat convert_to_euler: Pitch, Roll, Yaw from the transposed img2pose rotation as extrinsic
// xyz, with Roll and Yaw negated) and checked against the landmarks of both fixtures for pitch and
// yaw; the roll sign follows from the derivation only (docs/corpus.md, "Py-Feat": the certainty of
// each).
constexpr double kPitchSign = -1.0;
constexpr double kYawSign = 1.0;
constexpr double kRollSign = 1.0;

struct PyFeatOptions {
  double fps = 0;  // > 0: the video's frames per second; 0: derived from approx_time
};

// The face a frame kept, for reports and tests.
struct PyFeatKeptFace {
  int64_t frame = 0;
  int line = 0;  // of the file
  double x = 0, y = 0, width = 0, height = 0, score = 0;
};

struct PyFeatFileInfo {
  double fps = 0;                     // the rate used
  bool fps_from_approx_time = false;  // else PyFeatOptions::fps
  double fps_low = 0, fps_high = 0;   // from approx_time: every rate in (low, high] fits the rows
  int64_t frames = 0;                 // distinct frames
  int64_t track_starts = 0;           // frames that chose the largest face (first, or after loss)
  std::vector<PyFeatKeptFace> kept;   // one per frame that kept a face, in frame order
};

// Whether the header (the first non-blank line) is Py-Feat's: FaceScore and AU01 columns, no
// AU01_r (OpenFace's intensity column).
bool LooksLikePyFeatCsv(std::string_view text);

// A Py-Feat CSV -> openface samples (see above). `stats` and `info` may be null. `mapping` gives
// the transforms into model space (its column names are not used: Py-Feat's are fixed).
StatusOr<std::vector<Sample>> ParsePyFeatCsv(std::string_view text, const std::string& source,
                                             const PyFeatOptions& options, StreamFileStats* stats,
                                             PyFeatFileInfo* info,
                                             const InputMapping& mapping = InputMapping::Default());

}  // namespace sed
