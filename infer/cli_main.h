#pragma once
// What every sedmon binary's main() shares on its command line: the exit-code convention, the
// --version flag and what --json means. Exit codes (docs/architecture.md, "Exit codes"): 0 on
// success and for --help and
// --version, 2 on a usage error (a flag CLI11 rejects, which it would give 105-114, or a value main
// rejects), 1 on a runtime error (a file that cannot be read, a daemon that refuses, ...).
// `--json F` writes a report to the file F (atomically), `--json -` to stdout, and every report
// carries "schema_version".
// Thread-safety: call from main() only.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>

#include "infer/status.h"

namespace sed::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitRuntimeError = 1;
inline constexpr int kExitUsage = 2;

// The "schema_version" of every --json report: raised when a field changes meaning or goes away
// (a field added leaves it), so that a script reading reports can refuse one it does not know.
inline constexpr int kReportSchemaVersion = 1;

// Adds --version, which prints "<program> <sedmon version>" on stdout and exits 0.
void AddVersionFlag(CLI::App& app, const std::string& program);

// Parses argv into app, running its (and its subcommands') callbacks. Returns nullopt when main()
// should go on, else the code main() should return: 0 after --help or --version (printed on
// stdout), kExitUsage after CLI11's message on stderr for a parse error, the code of a
// CLI::RuntimeError a callback threw, or kExitRuntimeError for any other exception a callback let
// out (its what() on stderr, after the program's name).
std::optional<int> ParseFlags(CLI::App& app, int argc, const char* const* argv);

// Writes report, with "schema_version" added, to stdout when path is "-", else atomically to the
// file path (infer/atomic_file.h). REQUIRES: report is an object.
Status WriteJsonReport(const std::string& path, nlohmann::json report);

// Where a command prints its human-readable report: stdout, or stderr when `--json -` (json_path)
// takes stdout, so that what is piped is JSON alone.
std::ostream& TextOut(const std::string& json_path);

}  // namespace sed::cli

// CLI11_PARSE with the convention above: returns from main() unless it should go on.
#define SED_PARSE_FLAGS(app, argc, argv)                                            \
  if (std::optional<int> sed_parse_exit_ = ::sed::cli::ParseFlags(app, argc, argv)) \
  return *sed_parse_exit_
