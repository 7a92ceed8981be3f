#include "sedmon/features.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "sedmon/stream_transform.h"

namespace sed {
namespace {

constexpr std::array<StreamInfo, kNumStreams> kStreams = {{
    {StreamId::kRobot, "robot", 7, feat::kSonarFront},
    {StreamId::kOpenFace, "openface", 22, feat::kGazeYaw},
    {StreamId::kOpenSmile, "opensmile", 16, feat::kVoicingProb},
    {StreamId::kDialog, "dialog", 3, feat::kRobotSpeaking},
}};
static_assert(7 + 22 + 16 + 3 == kNumRawFeatures, "streams cover the 48 features");

using T = Transform;
constexpr double kAuScale = 5.0;  // OpenFace writes AU intensities 0-5; the paper's are in [0, 1]
constexpr const char* kAuUnit = "OpenFace AU intensity 0-5";
constexpr const char* kMfccUnit = "openSMILE MFCC";

// Columns are the names the tools write: robot.csv (sedmon's NAOqi topics), OpenFace 2.x
// FeatureExtraction, openSMILE's prosodyAcf + MFCC12_E_D_A configs (the `default` mapping).
const std::array<RawFeatureInfo, kNumRawFeatures> kTable = {{
    {StreamId::kRobot, "sonar_front", "sonar_front", "m", T::kNone, 1},
    {StreamId::kRobot, "face_distance", "face_distance", "m", T::kNone, 1},
    {StreamId::kRobot, "head_x", "head_x", "m (torso frame)", T::kNone, 1},
    {StreamId::kRobot, "head_y", "head_y", "m (torso frame)", T::kNone, 1},
    {StreamId::kRobot, "head_z", "head_z", "m (torso frame)", T::kNone, 1},
    {StreamId::kRobot, "engagement_zone", "engagement_zone", "zone 0-3 (0 unknown)", T::kNone, 1},
    {StreamId::kRobot, "looking_at_robot", "looking_at_robot", "0/1", T::kNone, 1},
    {StreamId::kOpenFace, "gaze_yaw", "gaze_angle_x", "rad", T::kNone, 1},
    {StreamId::kOpenFace, "gaze_pitch", "gaze_angle_y", "rad", T::kNone, 1},
    {StreamId::kOpenFace, "head_yaw", "pose_Ry", "rad", T::kNone, 1},
    {StreamId::kOpenFace, "head_pitch", "pose_Rx", "rad", T::kNone, 1},
    {StreamId::kOpenFace, "head_roll", "pose_Rz", "rad", T::kNone, 1},
    {StreamId::kOpenFace, "AU01", "AU01_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU02", "AU02_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU04", "AU04_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU05", "AU05_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU06", "AU06_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU07", "AU07_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU09", "AU09_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU10", "AU10_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU12", "AU12_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU14", "AU14_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU15", "AU15_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU17", "AU17_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU20", "AU20_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU23", "AU23_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU25", "AU25_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU26", "AU26_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenFace, "AU45", "AU45_r", kAuUnit, T::kDivide, kAuScale},
    {StreamId::kOpenSmile, "voicing_prob", "voiceProb_sma", "probability 0-1", T::kNone, 1},
    {StreamId::kOpenSmile, "f0", "F0_sma", "Hz (0 unvoiced)", T::kNone, 1},
    {StreamId::kOpenSmile, "loudness", "pcm_loudness_sma", "openSMILE loudness", T::kNone, 1},
    {StreamId::kOpenSmile, "log_energy", "pcm_LOGenergy_sma", "ln energy", T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc1", "mfcc_sma[1]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc2", "mfcc_sma[2]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc3", "mfcc_sma[3]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc4", "mfcc_sma[4]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc5", "mfcc_sma[5]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc6", "mfcc_sma[6]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc7", "mfcc_sma[7]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc8", "mfcc_sma[8]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc9", "mfcc_sma[9]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc10", "mfcc_sma[10]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc11", "mfcc_sma[11]", kMfccUnit, T::kNone, 1},
    {StreamId::kOpenSmile, "mfcc12", "mfcc_sma[12]", kMfccUnit, T::kNone, 1},
    {StreamId::kDialog, "robot_speaking", "robot_speaking", "0/1", T::kNone, 1},
    {StreamId::kDialog, "robot_speech_duration", "robot_speech_duration",
     "s since the robot's turn began (0 outside one)", T::kNone, 1},
    {StreamId::kDialog, "user_speech_duration", "user_speech_duration",
     "s since the user's turn began (0 outside one)", T::kNone, 1},
    // DialogUnit(kUtteranceDuration, ...) gives the units of the other definition.
}};

}  // namespace

const char* DialogFeaturesName(DialogFeatures d) {
  return d == DialogFeatures::kUtteranceDuration ? "utterance-duration" : "turn-elapsed";
}

StatusOr<DialogFeatures> ParseDialogFeatures(const std::string& name) {
  if (name == "turn-elapsed") return DialogFeatures::kTurnElapsed;
  if (name == "utterance-duration") return DialogFeatures::kUtteranceDuration;
  return Status::InvalidArgument("dialog features '" + name +
                                 "': expected turn-elapsed or utterance-duration");
}

const char* DialogUnit(DialogFeatures d, int value) {
  if (d == DialogFeatures::kTurnElapsed || value == 0) {
    return RawFeatureTable()[feat::kRobotSpeaking + value].unit;
  }
  return value == 1 ? "s, the length of the robot's current utterance (no sample outside one)"
                    : "s, the length of the user's current utterance (no sample outside one)";
}

const char* TransformName(Transform t) {
  switch (t) {
    case Transform::kNone:
      return "none";
    case Transform::kDivide:
      return "divide";
    case Transform::kLog:
      return "log";
  }
  return "?";
}

const std::array<RawFeatureInfo, kNumRawFeatures>& RawFeatureTable() { return kTable; }

InputMapping InputMapping::Default() {
  InputMapping m;
  for (int f = 0; f < kNumRawFeatures; ++f) {
    m.inputs_[f] = {kTable[f].column, kTable[f].transform, kTable[f].divisor};
  }
  return m;
}

InputMapping InputMapping::Untransformed() const {
  InputMapping m = *this;
  for (FeatureInput& in : m.inputs_) {
    in.transform = Transform::kNone;
    in.divisor = 1.0;
  }
  return m;
}

float InputMapping::ToModel(int feature, float raw) const {
  const FeatureInput& in = inputs_[feature];
  const double x = raw;  // the same double whether the float came from a CSV or from the wire
  switch (in.transform) {
    case Transform::kNone:
      return raw;
    case Transform::kDivide:
      return DivideToModel(raw, in.divisor);
    case Transform::kLog:
      return static_cast<float>(std::log(std::max(x, kLogFloor)));
  }
  return raw;
}

// The whole-sample form is StreamTransform's (infer/features/include/sedmon/stream_transform.h):
// one implementation.
Status InputMapping::ToModel(Sample* sample) const {
  return StreamTransform(*this, sample->stream).Apply(sample);
}

nlohmann::json InputMapping::ToJson() const {
  nlohmann::json out = nlohmann::json::array();
  for (int f = 0; f < kNumRawFeatures; ++f) {
    nlohmann::json e = {{"feature", RawFeatureNames()[f]},
                        {"column", inputs_[f].column},
                        {"transform", TransformName(inputs_[f].transform)}};
    if (inputs_[f].transform == Transform::kDivide) e["divisor"] = inputs_[f].divisor;
    out.push_back(std::move(e));
  }
  return out;
}

StatusOr<InputMapping> InputMapping::FromJson(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != kNumRawFeatures) {
    return Status::InvalidArgument("input mapping: expected an array of 48 entries, got " +
                                   j.dump().substr(0, 60));
  }
  InputMapping m;
  for (int f = 0; f < kNumRawFeatures; ++f) {
    const nlohmann::json& e = j[f];
    const std::string where =
        "input mapping entry " + std::to_string(f) + " (" + RawFeatureNames()[f] + "): ";
    if (!e.is_object() || !e.contains("feature") || !e["feature"].is_string() ||
        !e.contains("column") || !e["column"].is_string() || !e.contains("transform") ||
        !e["transform"].is_string()) {
      return Status::InvalidArgument(where + "expected {\"feature\", \"column\", \"transform\"}");
    }
    if (e["feature"].get<std::string>() != RawFeatureNames()[f]) {
      return Status::InvalidArgument(where + "names feature '" + e["feature"].get<std::string>() +
                                     "': the model's features are in another order");
    }
    FeatureInput& in = m.inputs_[f];
    in.column = e["column"].get<std::string>();
    const std::string t = e["transform"].get<std::string>();
    if (t == "none") {
      in.transform = Transform::kNone;
    } else if (t == "log") {
      in.transform = Transform::kLog;
    } else if (t == "divide" && e.contains("divisor") && e["divisor"].is_number() &&
               e["divisor"].get<double>() > 0) {
      in.transform = Transform::kDivide;
      in.divisor = e["divisor"].get<double>();
    } else {
      return Status::InvalidArgument(where + "transform '" + t +
                                     "': expected none, log, or divide with a divisor > 0");
    }
  }
  return m;
}

const StreamInfo& GetStreamInfo(StreamId id) { return kStreams[StreamIndex(id)]; }

StatusOr<StreamId> StreamFromName(std::string_view name) {
  for (const auto& s : kStreams) {
    if (name == s.name) return s.id;
  }
  return Status::InvalidArgument("unknown stream '" + std::string(name) +
                                 "': expected robot, openface, opensmile or dialog");
}

StatusOr<StreamId> StreamFromNumber(int number) {
  if (number < 1 || number > kNumStreams) {
    return Status::InvalidArgument("unknown stream number " + std::to_string(number) +
                                   ": expected 1 (robot) to 4 (dialog)");
  }
  return static_cast<StreamId>(number);
}

const std::array<std::string, kNumRawFeatures>& RawFeatureNames() {
  static const std::array<std::string, kNumRawFeatures> names = [] {
    std::array<std::string, kNumRawFeatures> n;
    for (int f = 0; f < kNumRawFeatures; ++f) n[f] = kTable[f].name;
    return n;
  }();
  return names;
}

const std::vector<std::string>& BlockFeatureNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& n : RawFeatureNames()) v.push_back(n + "_mean");
    for (const auto& n : RawFeatureNames()) v.push_back(n + "_var");
    return v;
  }();
  return names;
}

Status ValidateSample(StreamId stream, int width, const void* values, double t) {
  const auto* bytes = static_cast<const uint8_t*>(values);
  const StreamInfo& info = GetStreamInfo(stream);
  if (width != info.width) {
    return Status::InvalidArgument(std::string("stream ") + info.name + " takes " +
                                   std::to_string(info.width) + " values, got " +
                                   std::to_string(width));
  }
  if (!std::isfinite(t)) return Status::InvalidArgument("timestamp is not a finite number");
  if (std::fabs(t) > kMaxTimestampSeconds) {
    return Status::InvalidArgument("timestamp " + std::to_string(t) + " is beyond +-1e12 s");
  }
  // One OR over the exponent bits, without a branch (the daemon's hot path: every sample); the
  // message is formatted only for a bad sample.
  uint32_t nonfinite = 0;
  for (int i = 0; i < width; ++i) {
    uint32_t bits;
    std::memcpy(&bits, bytes + 4 * i, sizeof bits);
    nonfinite |= static_cast<uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
  }
  if (nonfinite == 0) return Status::Ok();
  for (int i = 0; i < width; ++i) {
    float v;
    std::memcpy(&v, bytes + 4 * i, sizeof v);
    if (!std::isfinite(v)) {
      return Status::InvalidArgument(std::string("stream ") + info.name + " value " +
                                     std::to_string(i) + " (" +
                                     RawFeatureNames()[info.first_feature + i] +
                                     ") is not finite: mark a missing value with missing_mask");
    }
  }
  return Status::Ok();
}

}  // namespace sed
