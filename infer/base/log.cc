#include "sedmon/log.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>

namespace sed {
namespace {

const char* LevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarn:
      return "warn";
    case LogLevel::kError:
      return "error";
  }
  return "info";
}

LogLevel InitialLevel() {
  const char* env = std::getenv("SED_LOG_LEVEL");
  if (env == nullptr) return LogLevel::kInfo;
  if (std::strcmp(env, "debug") == 0) return LogLevel::kDebug;
  if (std::strcmp(env, "warn") == 0) return LogLevel::kWarn;
  if (std::strcmp(env, "error") == 0) return LogLevel::kError;
  return LogLevel::kInfo;
}

std::atomic<int>& Threshold() {
  static std::atomic<int> level{static_cast<int>(InitialLevel())};
  return level;
}

void AppendValue(const std::string& v, std::string* out) {
  const bool quote = v.empty() || v.find_first_of(" \t\"=\n\r\\") != std::string::npos;
  if (!quote) {
    out->append(v);
    return;
  }
  out->push_back('"');
  for (char c : v) {
    if (c == '"' || c == '\\') {
      out->push_back('\\');
      out->push_back(c);
    } else if (c == '\n') {
      out->append("\\n");
    } else if (c == '\r') {
      out->append("\\r");
    } else {
      out->push_back(c);
    }
  }
  out->push_back('"');
}

}  // namespace

void SetLogLevel(LogLevel level) { Threshold().store(static_cast<int>(level)); }

std::string FormatLogFields(LogLevel level, const char* event,
                            std::initializer_list<LogField> fields) {
  std::string line = "level=";
  line += LevelName(level);
  line += " event=";
  line += event;
  for (const LogField& f : fields) {
    line.push_back(' ');
    line += f.first;
    line.push_back('=');
    AppendValue(f.second, &line);
  }
  return line;
}

void LogEvent(LogLevel level, const char* event, std::initializer_list<LogField> fields) {
  if (static_cast<int>(level) < Threshold().load(std::memory_order_relaxed)) return;
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto micros =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char ts[48];
  const size_t n = std::strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(ts + n, sizeof ts - n, ".%06ldZ", static_cast<long>(micros));
  std::string line = "ts=";
  line += ts;
  line.push_back(' ');
  line += FormatLogFields(level, event, fields);
  line.push_back('\n');
  // One write per line; a short write on a pipe to a slow reader is not retried (logs are best
  // effort).
  ssize_t ignored = ::write(STDERR_FILENO, line.data(), line.size());
  (void)ignored;
}

}  // namespace sed
