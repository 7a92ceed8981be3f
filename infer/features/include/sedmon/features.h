#pragma once
// The feature schema shared by every part of sedmon: the 48 raw features of the paper's Table 1,
// grouped in the four streams a robot sends (infer/../proto/sed.proto, enum Stream), and the 96
// integrated features (mean and population variance of each raw feature over a 500 ms block).
// The order defined here is the order of the model's input; it never changes within a protocol
// version. Thread-safety: constants only.

#include <array>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/status.h"

namespace sed {

constexpr double kBlockSeconds = 0.5;  // temporal integration window (paper, section 5.3)
constexpr int kNumRawFeatures = 48;
constexpr int kNumBlockFeatures = 2 * kNumRawFeatures;  // <f>_mean for all f, then <f>_var

// Values equal to the proto enum sed.v1.Stream.
enum class StreamId : int {
  kRobot = 1,      // robot.csv: NAOqi sonar, people perception, engagement zones, gaze analysis
  kOpenFace = 2,   // openface.csv: OpenFace 2.x gaze, head pose, action units
  kOpenSmile = 3,  // opensmile.csv: openSMILE LLDs
  kDialog = 4,     // derived from the TurnTalk tier (or the robot's TTS/ASR topics online)
};
constexpr int kNumStreams = 4;
constexpr int kMaxStreamWidth = 22;
constexpr std::array<StreamId, kNumStreams> kAllStreams = {StreamId::kRobot, StreamId::kOpenFace,
                                                           StreamId::kOpenSmile, StreamId::kDialog};

struct StreamInfo {
  StreamId id;
  const char* name;   // "robot", "openface", "opensmile", "dialog"
  int width;          // number of raw features the stream carries
  int first_feature;  // index of its first raw feature in the 48
};

// REQUIRES: id is one of kAllStreams.
const StreamInfo& GetStreamInfo(StreamId id);
// Index 0..3 of a stream in kAllStreams (for per-stream arrays).
inline int StreamIndex(StreamId id) { return static_cast<int>(id) - 1; }
StatusOr<StreamId> StreamFromName(std::string_view name);
StatusOr<StreamId> StreamFromNumber(int number);

// Names of the 48 raw features in model order ("sonar_front", ..., "user_speech_duration").
const std::array<std::string, kNumRawFeatures>& RawFeatureNames();
// Names of the 96 block features in model order: "<raw>_mean" x48 then "<raw>_var" x48.
const std::vector<std::string>& BlockFeatureNames();

// Raw feature indices, in model order.
namespace feat {
enum : int {
  kSonarFront = 0,
  kFaceDistance,
  kHeadX,
  kHeadY,
  kHeadZ,
  kEngagementZone,
  kLookingAtRobot,
  kGazeYaw,  // 7: first OpenFace feature
  kGazePitch,
  kHeadYaw,
  kHeadPitch,
  kHeadRoll,
  kAU01,
  kAU02,
  kAU04,
  kAU05,
  kAU06,
  kAU07,
  kAU09,
  kAU10,
  kAU12,
  kAU14,
  kAU15,
  kAU17,
  kAU20,
  kAU23,
  kAU25,
  kAU26,
  kAU45,
  kVoicingProb,  // 29: first openSMILE feature
  kF0,
  kLoudness,
  kLogEnergy,
  kMfcc1,
  kMfcc2,
  kMfcc3,
  kMfcc4,
  kMfcc5,
  kMfcc6,
  kMfcc7,
  kMfcc8,
  kMfcc9,
  kMfcc10,
  kMfcc11,
  kMfcc12,
  kRobotSpeaking,  // 45: first dialog feature
  kRobotSpeechDuration,
  kUserSpeechDuration,
  kCount
};
}  // namespace feat
static_assert(feat::kCount == kNumRawFeatures, "48 raw features");

// How a tool's raw value becomes a model input (the one transform, applied by the CSV parsers and
// by the daemon's session alike): kNone keeps it, kDivide divides it by `divisor` (OpenFace's AU
// intensities 0-5 -> [0, 1], as the paper states), kLog takes ln(max(x, kLogFloor)).
enum class Transform : uint8_t { kNone, kDivide, kLog };
constexpr double kLogFloor = 1e-10;
// "none", "divide", "log".
const char* TransformName(Transform t);

// One of the 48 raw features as a robot sends it: its stream, its model name, the column of the
// source tool's output that carries it, the unit of that column, and the default transform.
struct RawFeatureInfo {
  StreamId stream;
  const char* name;    // model name, RawFeatureNames()[i]
  const char* column;  // source tool's column: "AU12_r", "gaze_angle_x", "pcm_loudness_sma"
  const char* unit;    // what the robot sends: "rad", "m", "OpenFace intensity 0-5", ...
  Transform transform;
  double divisor;  // kDivide only
};
// The protocol's table, in model order (docs/daemon.md, "What a robot sends").
const std::array<RawFeatureInfo, kNumRawFeatures>& RawFeatureTable();

// The mapping a model was trained with, from each raw feature's source column to its model input.
// The default is RawFeatureTable(); a corpus may name other openSMILE columns
// (train/corpus/include/sedmon/stream_csv.h OpenSmileMapping), and the exported model records the
// mapping it saw (ModelInfo), so that the daemon applies exactly the transforms training applied.
// Thread-safety: a value.
struct Sample;
struct FeatureInput {
  std::string column;
  Transform transform = Transform::kNone;
  double divisor = 1.0;
  bool operator==(const FeatureInput& o) const {
    return column == o.column && transform == o.transform && divisor == o.divisor;
  }
};
class InputMapping {
 public:
  static InputMapping Default();
  // The same columns with every transform kNone: what reads a tool's values as they are (a robot
  // simulator replaying files).
  InputMapping Untransformed() const;

  const FeatureInput& operator[](int feature) const { return inputs_[feature]; }
  FeatureInput& at(int feature) { return inputs_[feature]; }

  // The one transform from a tool's value to model space. REQUIRES: 0 <= feature < 48, raw finite.
  // The result may be non-finite only for kDivide by a tiny divisor (never in the table).
  float ToModel(int feature, float raw) const;
  // A sample's values in place (all of them, masked or not: a masked value is ignored later).
  // InvalidArgument naming the feature when a result is not finite.
  Status ToModel(Sample* sample) const;

  // [{"feature", "column", "transform", "divisor"}] x48 in model order.
  nlohmann::json ToJson() const;
  // The reverse; an error names the entry and what was expected.
  static StatusOr<InputMapping> FromJson(const nlohmann::json& j);
  bool operator==(const InputMapping& o) const { return inputs_ == o.inputs_; }

 private:
  std::array<FeatureInput, kNumRawFeatures> inputs_;
};

// What the three DIALOG values mean: a model is trained on one definition and a robot must send
// that one (ModelInfo::dialog, Welcome.dialog_features). docs/models.md, "What the paper leaves
// open":
//   kTurnElapsed (sedmon's, the default): robot_speaking 1 inside a Robot turn, else 0; each
//     duration the seconds since the current Robot / User turn began, 0 outside one; causal, a
//     sample every 0.1 s.
//   kUtteranceDuration (the authors' preprocessing code): inside an utterance, robot_speaking 1 or
//     0 and the whole utterance's length as its speaker's duration (0 for the other); no sample
//     outside an utterance (the block's dialog values are missing); one sample per block. A user's
//     utterance length is only known when it ends: online it needs the ASR's end of utterance.
enum class DialogFeatures : uint8_t { kTurnElapsed, kUtteranceDuration };
// "turn-elapsed", "utterance-duration".
const char* DialogFeaturesName(DialogFeatures d);
StatusOr<DialogFeatures> ParseDialogFeatures(const std::string& name);
// The unit a robot sends DIALOG value `value` (0..2) in, under definition d.
const char* DialogUnit(DialogFeatures d, int value);

// Largest |t| a sample may carry, in seconds. A finite timestamp beyond it (1e300 is finite) would
// give a block index that does not fit in int64 (BlockIndexOf: undefined behaviour, found by
// tests/fuzz/session_fuzz.cc). 1e12 s is ~31,700 years: Unix time in seconds is far inside it.
constexpr double kMaxTimestampSeconds = 1e12;

// One sample of one stream: `values[0..width)` are the stream's raw features in order; bit i of
// `missing_mask` marks value i as missing. A stream sample with every bit set is no sample.
struct Sample {
  StreamId stream = StreamId::kRobot;
  double t = 0;  // seconds on the interaction clock
  std::array<float, kMaxStreamWidth> values{};
  uint64_t missing_mask = 0;
};

// Checks a sample's stream, width, values (finite) and time (finite, |t| <= kMaxTimestampSeconds)
// before it enters the pipeline; `width` is the number of values the sender gave. `values`: width
// float32s in the host's order at any alignment (a float array, or the packed field of a frame,
// read where it arrived: the daemon checks them before it copies them). The message names the
// stream, the value and what was expected.
Status ValidateSample(StreamId stream, int width, const void* values, double t);

}  // namespace sed
