#pragma once
// What every sedmon binary's main() shares on its command line: the exit-code convention, the
// --version flag and what --json means. Exit codes (docs/architecture.md, "Exit codes"): 0 on
// success and for --help and
// --version, 2 on a usage error (a flag CLI11 rejects, which it would give 105-114, or a value main
// rejects), 1 on a runtime error (a file that cannot be read, a daemon that refuses, ...).
// `--json F` writes a report to the file F (atomically), `--json -` to stdout, and every report
// carries "schema_version". `--config FILE` (AddConfigFile) reads flags from a file.
// Thread-safety: call from main() only.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>

#include "sedmon/status.h"

namespace sed::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitRuntimeError = 1;
inline constexpr int kExitUsage = 2;

// The "schema_version" of every --json report: raised when a field changes meaning or goes away
// (a field added leaves it), so that a script reading reports can refuse one it does not know.
inline constexpr int kReportSchemaVersion = 1;

// Adds --version, which prints "<program> <sedmon version>" on stdout and exits 0.
void AddVersionFlag(CLI::App& app, const std::string& program);

// Adds --config FILE and --print-config to app (call it before adding app's other flags).
//   --config FILE: every flag of app not on the command line may be set in FILE, CLI11's TOML-like
//     config format: `key = value` a line, the key the long flag without "--", `#` a comment. The
//     command line wins over the file. Read only when given: a binary started by hand never reads
//     a file in /etc behind its user's back. An unknown key, a key twice or a bad value is a usage
//     error whose message names the file and the key (ParseFlags).
//   --print-config: prints ConfigFileText(app) once parsed (so after --config and the command
//     line) and exits 0.
void AddConfigFile(CLI::App& app);

// A config file for app that --config reads back: a header, then every flag that may be set in a
// file, its description as a comment above it; a flag set (on the command line or by --config)
// appears with its value, the others commented out with their default ("key =" when it has none).
std::string ConfigFileText(const CLI::App& app);

// Parses argv into app, running its (and its subcommands') callbacks. Returns nullopt when main()
// should go on, else the code main() should return: 0 after --help, --version or --print-config
// (printed on stdout), kExitUsage after CLI11's message on stderr for a parse error (naming the
// file and key when it came from --config), the code of a CLI::RuntimeError a callback threw, or
// kExitRuntimeError for any other exception a callback let out (its what() on stderr, after the
// program's name).
std::optional<int> ParseFlags(CLI::App& app, int argc, const char* const* argv);

// Where the value of `flag` ("--listen") came from, for a message about a value main() rejects
// after ParseFlags: "FILE: key 'listen'" when --config's file set it, else the flag itself.
std::string FlagOrigin(const CLI::App& app, const std::string& flag);

// Writes report, with "schema_version" added, to stdout when path is "-", else atomically to the
// file path (infer/base/include/sedmon/atomic_file.h). REQUIRES: report is an object.
Status WriteJsonReport(const std::string& path, nlohmann::json report);

// An output a command will write, as its flag gives it: `path` empty (not asked for) or "-"
// (stdout) is not checked; `folder`: a folder the command creates and fills (--plots).
struct OutputArg {
  const char* flag;
  const std::string& path;
  bool folder = false;
};
// The one check of a command's outputs, called before any work (before a corpus is read or a
// model trained), so that a typo costs a second and not the run: every file's folder exists and
// is writable (sedmon/atomic_file.h CheckOutputPath), every folder can be created
// (CheckOutputFolder). The first that fails, as "--flag: <reason naming the path>".
Status CheckOutputs(std::initializer_list<OutputArg> outputs);

// Where a command prints its human-readable report: stdout, or stderr when `--json -` (json_path)
// takes stdout, so that what is piped is JSON alone.
std::ostream& TextOut(const std::string& json_path);

}  // namespace sed::cli

// CLI11_PARSE with the convention above: returns from main() unless it should go on.
#define SED_PARSE_FLAGS(app, argc, argv)                                            \
  if (std::optional<int> sed_parse_exit_ = ::sed::cli::ParseFlags(app, argc, argv)) \
  return *sed_parse_exit_
