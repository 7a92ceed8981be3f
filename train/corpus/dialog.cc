#include "dialog.h"

#include <algorithm>
#include <cmath>

namespace sed {
namespace {

std::vector<Sample> TurnElapsed(const std::vector<Segment>& turns, double begin, double end) {
  std::vector<Sample> out;
  const auto k0 = static_cast<int64_t>(std::ceil(begin * kDialogRateHz));
  const auto k1 = static_cast<int64_t>(std::ceil(end * kDialogRateHz));
  out.reserve(static_cast<size_t>(std::max<int64_t>(k1 - k0, 0)));
  for (int64_t k = k0; k < k1; ++k) {
    const double t = static_cast<double>(k) / kDialogRateHz;
    Sample s;
    s.stream = StreamId::kDialog;
    s.t = t;
    double robot_elapsed = 0, user_elapsed = 0;
    bool robot = false;
    for (const Segment& turn : turns) {
      if (turn.start <= t && t < turn.end) {
        if (turn.value == "Robot") {
          robot = true;
          robot_elapsed = std::max(robot_elapsed, t - turn.start);
        } else {
          user_elapsed = std::max(user_elapsed, t - turn.start);
        }
      }
    }
    s.values[0] = robot ? 1.0f : 0.0f;
    s.values[1] = static_cast<float>(robot_elapsed);
    s.values[2] = static_cast<float>(user_elapsed);
    out.push_back(s);
  }
  return out;
}

const Segment* Holding(const std::vector<Segment>& segments, double t) {
  for (const Segment& s : segments) {
    if (s.start <= t && t < s.end) return &s;
  }
  return nullptr;
}

std::vector<Sample> UtteranceDuration(const std::vector<Segment>& turns,
                                      const std::vector<Segment>& utterances, double begin,
                                      double end) {
  const std::vector<Segment>& spoken = utterances.empty() ? turns : utterances;
  std::vector<Sample> out;
  const auto b0 = static_cast<int64_t>(std::ceil(begin / kBlockSeconds));
  const auto b1 = static_cast<int64_t>(std::ceil(end / kBlockSeconds));
  for (int64_t b = b0; b < b1; ++b) {
    const double t = static_cast<double>(b) * kBlockSeconds;
    const Segment* u = Holding(spoken, t);
    if (u == nullptr) continue;
    // The speaker is the turn that holds the utterance's start; an utterance outside every turn
    // has no speaker, and the authors' code leaves its values missing too.
    const Segment* turn = utterances.empty() ? u : Holding(turns, u->start);
    if (turn == nullptr) continue;
    const bool robot = turn->value == "Robot";
    const auto length = static_cast<float>(u->end - u->start);
    Sample s;
    s.stream = StreamId::kDialog;
    s.t = t;
    s.values[0] = robot ? 1.0f : 0.0f;
    s.values[1] = robot ? length : 0.0f;
    s.values[2] = robot ? 0.0f : length;
    out.push_back(s);
  }
  return out;
}

}  // namespace

std::vector<Sample> DialogSamples(DialogFeatures definition, const std::vector<Segment>& turns,
                                  const std::vector<Segment>& utterances, double begin,
                                  double end) {
  if (!(end > begin)) return {};
  return definition == DialogFeatures::kUtteranceDuration
             ? UtteranceDuration(turns, utterances, begin, end)
             : TurnElapsed(turns, begin, end);
}

void DialogSpan(const std::vector<Sample>& others, const std::vector<Segment>& interaction,
                double* begin, double* end) {
  double b = 0, e = 0;
  bool any = false;
  for (const Sample& s : others) {
    b = any ? std::min(b, s.t) : s.t;
    e = any ? std::max(e, s.t) : s.t;
    any = true;
  }
  if (!any) {
    for (const Segment& seg : interaction) {
      b = any ? std::min(b, seg.start) : seg.start;
      e = any ? std::max(e, seg.end) : seg.end;
      any = true;
    }
  }
  *begin = b;
  // Just past the last sample, so that a dialog sample at its time is in the span.
  *end = e + 1e-9;
}

}  // namespace sed
