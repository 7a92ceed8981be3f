#include "sedmon/bad_rows.h"

#include <cmath>
#include <cstdio>

#include "sedmon/features.h"

namespace sed {

Status CheckRowTime(const std::string& column, double t, double previous) {
  if (!(t < previous)) return Status::Ok();
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.6f is before the previous row's %.6f", t, previous);
  return Status::InvalidArgument("column '" + column + "': timestamp " + buf +
                                 ": timestamps must not decrease");
}

int RawIntegerMax(int feature) {
  switch (feature) {
    case feat::kEngagementZone:
      return 3;
    case feat::kLookingAtRobot:
      return 1;
    default:
      return -1;
  }
}

Status CheckIntegerField(const std::string& column, std::string_view text, double v, int max) {
  if (v == std::floor(v) && v >= 0 && v <= max) return Status::Ok();
  constexpr size_t kMaxShown = 40;
  const std::string shown = text.size() > kMaxShown
                                ? "'" + std::string(text.substr(0, kMaxShown)) + "...'"
                                : "'" + std::string(text) + "'";
  return Status::InvalidArgument("column '" + column + "': expected an integer 0.." +
                                 std::to_string(max) + ", found " + shown);
}

Status BadRows::Add(std::string where) {
  if (policy_ == BadRowPolicy::kFail) return Status::InvalidArgument(std::move(where));
  if (count_++ == 0) first_ = where;
  last_ = std::move(where);
  return Status::Ok();
}

}  // namespace sed
