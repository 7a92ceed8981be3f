#pragma once
// The feature schema shared by every part of sedmon: the 48 raw features of the paper's Table 1,
// grouped in the four streams a robot sends (infer/../proto/sed.proto, enum Stream), and the 96
// integrated features (mean and population variance of each raw feature over a 500 ms block).
// The order defined here is the order of the model's input; it never changes within a protocol
// version. Thread-safety: constants only.

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "infer/status.h"

namespace sed {

constexpr double kBlockSeconds = 0.5;   // temporal integration window (paper, section 5.3)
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
  const char* name;  // "robot", "openface", "opensmile", "dialog"
  int width;         // number of raw features the stream carries
  int first_feature; // index of its first raw feature in the 48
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
  kSonarFront = 0, kFaceDistance, kHeadX, kHeadY, kHeadZ, kEngagementZone, kLookingAtRobot,
  kGazeYaw,  // 7: first OpenFace feature
  kGazePitch, kHeadYaw, kHeadPitch, kHeadRoll,
  kAU01, kAU02, kAU04, kAU05, kAU06, kAU07, kAU09, kAU10, kAU12, kAU14, kAU15, kAU17, kAU20,
  kAU23, kAU25, kAU26, kAU45,
  kVoicingProb,  // 29: first openSMILE feature
  kF0, kLoudness, kLogEnergy, kMfcc1, kMfcc2, kMfcc3, kMfcc4, kMfcc5, kMfcc6, kMfcc7, kMfcc8,
  kMfcc9, kMfcc10, kMfcc11, kMfcc12,
  kRobotSpeaking,  // 45: first dialog feature
  kRobotSpeechDuration, kUserSpeechDuration,
  kCount
};
}  // namespace feat
static_assert(feat::kCount == kNumRawFeatures, "48 raw features");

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
// before it enters the pipeline; `width` is the number of values the sender gave. The message names
// the stream, the value and what was expected.
Status ValidateSample(StreamId stream, int width, const float* values, double t);

}  // namespace sed
