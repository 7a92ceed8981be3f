#include "train/dialog.h"

#include <cmath>

namespace sed {

std::vector<Sample> DialogSamples(const std::vector<Segment>& turns, double begin, double end) {
  std::vector<Sample> out;
  if (!(end > begin)) return out;
  const auto k0 = static_cast<int64_t>(std::ceil(begin * kDialogRateHz));
  const auto k1 = static_cast<int64_t>(std::ceil(end * kDialogRateHz));
  out.reserve(static_cast<size_t>(k1 - k0));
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

}  // namespace sed
