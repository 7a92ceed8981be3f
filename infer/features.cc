#include "infer/features.h"

#include <cmath>

namespace sed {
namespace {

constexpr std::array<StreamInfo, kNumStreams> kStreams = {{
    {StreamId::kRobot, "robot", 7, feat::kSonarFront},
    {StreamId::kOpenFace, "openface", 22, feat::kGazeYaw},
    {StreamId::kOpenSmile, "opensmile", 16, feat::kVoicingProb},
    {StreamId::kDialog, "dialog", 3, feat::kRobotSpeaking},
}};
static_assert(7 + 22 + 16 + 3 == kNumRawFeatures, "streams cover the 48 features");

}  // namespace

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
  static const std::array<std::string, kNumRawFeatures> names = {
      "sonar_front", "face_distance", "head_x", "head_y", "head_z", "engagement_zone",
      "looking_at_robot", "gaze_yaw", "gaze_pitch", "head_yaw", "head_pitch", "head_roll",
      "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15",
      "AU17", "AU20", "AU23", "AU25", "AU26", "AU45", "voicing_prob", "f0", "loudness",
      "log_energy", "mfcc1", "mfcc2", "mfcc3", "mfcc4", "mfcc5", "mfcc6", "mfcc7", "mfcc8",
      "mfcc9", "mfcc10", "mfcc11", "mfcc12", "robot_speaking", "robot_speech_duration",
      "user_speech_duration"};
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

Status ValidateSample(StreamId stream, int width, const float* values, double t) {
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
  for (int i = 0; i < width; ++i) {
    if (!std::isfinite(values[i])) {
      return Status::InvalidArgument(std::string("stream ") + info.name + " value " +
                                     std::to_string(i) + " (" +
                                     RawFeatureNames()[info.first_feature + i] +
                                     ") is not finite: mark a missing value with missing_mask");
    }
  }
  return Status::Ok();
}

}  // namespace sed
