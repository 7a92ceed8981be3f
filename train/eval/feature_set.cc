#include "sedmon/feature_set.h"

#include <algorithm>
#include <limits>
#include <sstream>

#include "sedmon/corpus.h"

namespace sed {

bool FeatureSet::all() const { return used_count() == kNumBlockFeatures; }

std::array<bool, kNumBlockFeatures> FeatureSet::Used() const {
  std::array<bool, kNumBlockFeatures> used{};
  for (StreamId id : kAllStreams) {
    const bool stream_used =
        streams.empty() || std::find(streams.begin(), streams.end(), id) != streams.end();
    if (!stream_used) continue;
    const StreamInfo& s = GetStreamInfo(id);
    for (int f = s.first_feature; f < s.first_feature + s.width; ++f) {
      used[static_cast<size_t>(f)] = true;
      if (!means_only) used[static_cast<size_t>(kNumRawFeatures + f)] = true;
    }
  }
  return used;
}

int FeatureSet::used_count() const {
  const auto used = Used();
  return static_cast<int>(std::count(used.begin(), used.end(), true));
}

std::string FeatureSet::Describe() const {
  std::ostringstream out;
  out << (means_only ? "means" : "means and variances") << " of ";
  if (streams.empty()) {
    out << "every stream";
  } else {
    for (size_t k = 0; k < streams.size(); ++k)
      out << (k ? ", " : "") << GetStreamInfo(streams[k]).name;
  }
  out << " (" << used_count() << " of " << kNumBlockFeatures << " block features)";
  return out.str();
}

nlohmann::json FeatureSet::ToJson() const {
  nlohmann::json names = nlohmann::json::array();
  for (StreamId id : kAllStreams) {
    if (streams.empty() || std::find(streams.begin(), streams.end(), id) != streams.end())
      names.push_back(GetStreamInfo(id).name);
  }
  return {{"values", means_only ? "means" : "all"},
          {"streams", names},
          {"features_used", used_count()}};
}

StatusOr<FeatureSet> ParseFeatureSet(const std::string& values, const std::string& streams) {
  FeatureSet set;
  if (values == "means") {
    set.means_only = true;
  } else if (values != "all") {
    return Status::InvalidArgument("--features: expected 'all' or 'means', got '" + values + "'");
  }
  std::stringstream list(streams);
  std::string name;
  while (std::getline(list, name, ',')) {
    auto id = StreamFromName(name);
    if (!id.ok()) {
      return Status::InvalidArgument("--streams: unknown stream '" + name +
                                     "' (expected a comma-separated list of robot, openface, "
                                     "opensmile, dialog)");
    }
    if (std::find(set.streams.begin(), set.streams.end(), *id) != set.streams.end())
      return Status::InvalidArgument("--streams: '" + name + "' is listed twice");
    set.streams.push_back(*id);
  }
  if (!streams.empty() && set.streams.empty())
    return Status::InvalidArgument("--streams: no stream in '" + streams + "'");
  std::sort(set.streams.begin(), set.streams.end(),
            [](StreamId a, StreamId b) { return StreamIndex(a) < StreamIndex(b); });
  return set;
}

FeatureSet WithoutStream(const FeatureSet& set, StreamId stream) {
  FeatureSet out = set;
  if (out.streams.empty()) out.streams.assign(kAllStreams.begin(), kAllStreams.end());
  out.streams.erase(std::remove(out.streams.begin(), out.streams.end(), stream), out.streams.end());
  return out;
}

void ApplyFeatureSet(const FeatureSet& set, std::vector<InteractionData>* corpus) {
  const auto used = set.Used();
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  for (InteractionData& d : *corpus) {
    for (Block& b : d.blocks) {
      for (int f = 0; f < kNumBlockFeatures; ++f)
        if (!used[static_cast<size_t>(f)]) b.features[static_cast<size_t>(f)] = kNaN;
    }
  }
}

}  // namespace sed
