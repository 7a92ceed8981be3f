#include "sedmon/bad_rows.h"

#include <cstdio>

namespace sed {

Status CheckRowTime(const std::string& column, double t, double previous) {
  if (!(t < previous)) return Status::Ok();
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.6f is before the previous row's %.6f", t, previous);
  return Status::InvalidArgument("column '" + column + "': timestamp " + buf +
                                 ": timestamps must not decrease");
}

Status BadRows::Add(std::string where) {
  if (policy_ == BadRowPolicy::kFail) return Status::InvalidArgument(std::move(where));
  if (count_++ == 0) first_ = where;
  last_ = std::move(where);
  return Status::Ok();
}

}  // namespace sed
