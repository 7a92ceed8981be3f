#pragma once
// A progress line on stderr for long work: "label  done/total  pct%  elapsed  ETA". On a terminal
// it redraws one line (at most 10 times a second); otherwise (logs, CI) it prints a line every 10%.
// Thread-safety: Update may be called from any thread; calls are serialised.

#include <chrono>
#include <mutex>
#include <string>

namespace sed {

class Progress {
 public:
  Progress(std::string label, int64_t total);
  ~Progress();  // ends the line
  void Update(int64_t done, const std::string& detail = "");
  void Done(const std::string& detail = "");

 private:
  std::string label_;
  int64_t total_;
  bool tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
};

}  // namespace sed
