#include "infer/cli_main.h"

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "infer/atomic_file.h"
#include "infer/version.h"

namespace sed::cli {

void AddVersionFlag(CLI::App& app, const std::string& program) {
  app.set_version_flag("--version", program + " " + Version());
}

std::optional<int> ParseFlags(CLI::App& app, int argc, const char* const* argv) {
  try {
    app.parse(argc, argv);
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    // app.exit prints help and version on stdout, a parse error's message on stderr, nothing for a
    // RuntimeError (its thrower printed the message), and returns CLI11's own code.
    const int code = app.exit(e);
    if (code == static_cast<int>(CLI::ExitCodes::Success)) return kExitOk;
    if (e.get_name() == "RuntimeError") return code;
    return kExitUsage;
  } catch (const std::exception& e) {
    const std::string program = argc > 0 ? argv[0] : "sedmon";
    std::fprintf(stderr, "%s: error: %s\n", program.substr(program.find_last_of('/') + 1).c_str(),
                 e.what());
    return kExitRuntimeError;
  }
}

Status WriteJsonReport(const std::string& path, nlohmann::json report) {
  report["schema_version"] = kReportSchemaVersion;
  if (path == "-") {
    std::cout << report.dump(2) << "\n" << std::flush;
    if (!std::cout) return Status::IoError("--json -: writing to stdout failed");
    return Status::Ok();
  }
  return WriteFileAtomically(path, [&](std::ostream& out) { out << report.dump(2) << "\n"; });
}

std::ostream& TextOut(const std::string& json_path) {
  return json_path == "-" ? std::cerr : std::cout;
}

}  // namespace sed::cli
