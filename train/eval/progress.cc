#include "sedmon/progress.h"

#include <unistd.h>

#include <cstdio>

namespace sed {

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)),
      total_(total),
      tty_(::isatty(2) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_() {}

Progress::~Progress() { Done(); }

void Progress::Update(int64_t done, const std::string& detail) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double frac = total_ > 0 ? static_cast<double>(done) / total_ : 0.0;
  const int decile = static_cast<int>(frac * 10);
  if (tty_) {
    if (done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
  } else if (decile == last_decile_ && done < total_) {
    return;
  }
  last_draw_ = now;
  last_decile_ = decile;
  const double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0.0;
  std::fprintf(stderr, "%s[%s] %lld/%lld %3.0f%%  %.0fs elapsed  ETA %.0fs  %s%s", tty_ ? "\r" : "",
               label_.c_str(), static_cast<long long>(done), static_cast<long long>(total_),
               100 * frac, elapsed, eta, detail.c_str(), tty_ ? "\033[K" : "\n");
  std::fflush(stderr);
}

void Progress::Done(const std::string& detail) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "%s[%s] done in %.1fs %s\n", tty_ ? "\r\033[K" : "", label_.c_str(), elapsed,
               detail.c_str());
}

}  // namespace sed
