#pragma once
// Structured logs: one line per event on stderr, `ts=... level=... event=... key=value ...`, values
// quoted when they hold spaces, quotes or '='. One write(2) per line, so lines from several threads
// never interleave. Secrets (auth tokens) are never passed here.
// Thread-safety: LogEvent may be called from any thread.

#include <initializer_list>
#include <string>
#include <utility>

namespace sed {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

using LogField = std::pair<const char*, std::string>;

void LogEvent(LogLevel level, const char* event, std::initializer_list<LogField> fields = {});

// The line LogEvent writes, without the timestamp (for tests).
std::string FormatLogFields(LogLevel level, const char* event,
                            std::initializer_list<LogField> fields);

// Only events at or above this level are written (default kInfo;
// SED_LOG_LEVEL=debug|info|warn|error).
void SetLogLevel(LogLevel level);

}  // namespace sed
