#include "sedmon/cli_main.h"

#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "sedmon/atomic_file.h"
#include "sedmon/version.h"

namespace sed::cli {
namespace {

constexpr char kPrintConfigFlag[] = "--print-config";

std::string BaseName(const std::string& path) { return path.substr(path.find_last_of('/') + 1); }

// text as "# " lines of at most about 100 columns, broken at spaces.
void AppendComment(const std::string& text, std::string* out) {
  constexpr size_t kWidth = 98;
  std::istringstream words(text);
  std::string word, line;
  while (words >> word) {
    if (!line.empty() && line.size() + 1 + word.size() > kWidth) {
      *out += "# " + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) *out += "# " + line + "\n";
}

bool OnCommandLine(const std::string& flag, int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == flag || arg.rfind(flag + "=", 0) == 0) return true;
  }
  return false;
}

// CLI11 reports a bad key or value of a config file as it would a flag's, without the file; this
// puts the file and the key in front. nullopt: e did not come from the --config file.
std::optional<std::string> ConfigFileError(const CLI::App& app, const CLI::ParseError& e,
                                           const std::string& program, int argc,
                                           const char* const* argv) {
  const CLI::Option* config = app.get_config_ptr();
  if (config == nullptr || config->count() == 0) return std::nullopt;
  const std::string path = config->as<std::string>();
  if (dynamic_cast<const CLI::FileError*>(&e) != nullptr) {
    return "--config " + path + ": the file cannot be read";
  }
  std::vector<CLI::ConfigItem> items;
  try {
    items = CLI::ConfigTOML().from_file(path);
  } catch (const CLI::Error&) {
    return std::nullopt;
  }
  const std::string what = e.what();
  const bool config_error = dynamic_cast<const CLI::ConfigError*>(&e) != nullptr;
  for (const CLI::ConfigItem& item : items) {
    const std::string key = item.fullname();
    if (config_error) {
      if (what == "INI was not able to parse " + key) {
        return path + ": unknown key '" + key + "': not a flag of " + program + " (`" + program +
               " --print-config` lists the keys)";
      }
      if (what == key + ": This option is not allowed in a configuration file") {
        return path + ": key '" + key + "' may be given on the command line only";
      }
      continue;
    }
    // A key also on the command line is not read from the file: the error is the command line's.
    const std::string flag = "--" + key;
    if (OnCommandLine(flag, argc, argv)) continue;
    if (what.rfind(flag + ":", 0) == 0 || what.find(": " + flag + " =") != std::string::npos) {
      return path + ": key '" + key + "' = " + CLI::detail::ini_join(item.inputs) + ": " + what;
    }
  }
  return std::nullopt;
}

}  // namespace

void AddConfigFile(CLI::App& app) {
  app.set_config("--config", "",
                 "Read flags from this file (`key = value` a line, the flag without --); the "
                 "command line wins over it");
  app.allow_config_extras(CLI::config_extras_mode::error);
  app.add_flag(kPrintConfigFlag,
               "Print a config file of every flag (the values given, the defaults commented out) "
               "and exit")
      ->configurable(false);
}

std::string ConfigFileText(const CLI::App& app) {
  const std::string program = BaseName(app.get_name());
  std::string out;
  AppendComment(app.get_description(), &out);
  AppendComment("Read by `" + program + " --config FILE`, written by `" + program +
                    " --print-config`. A line `key = value` sets the flag --key; a flag given on "
                    "the command line wins. A commented-out key shows its default (none after "
                    "the =: no default).",
                &out);
  for (const CLI::Option* option : app.get_options()) {
    if (!option->get_configurable()) continue;
    out += "\n";
    AppendComment(option->get_description(), &out);
    const std::string& key = option->get_single_name();
    if (option->count() > 0) {
      out += key + " = " + CLI::detail::ini_join(option->reduced_results()) + "\n";
    } else if (!option->get_default_str().empty()) {
      out +=
          "# " + key + " = " + CLI::detail::convert_arg_for_ini(option->get_default_str()) + "\n";
    } else if (option->get_expected_min() == 0) {
      out += "# " + key + " = false\n";
    } else {
      out += "# " + key + " =\n";
    }
  }
  return out;
}

void AddVersionFlag(CLI::App& app, const std::string& program) {
  app.set_version_flag("--version", program + " " + Version());
}

std::optional<int> ParseFlags(CLI::App& app, int argc, const char* const* argv) {
  const std::string program = BaseName(argc > 0 ? argv[0] : "sedmon");
  try {
    app.parse(argc, argv);
    if (const CLI::Option* print = app.get_option_no_throw(kPrintConfigFlag);
        print != nullptr && print->count() > 0) {
      std::cout << ConfigFileText(app) << std::flush;
      return kExitOk;
    }
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    if (std::optional<std::string> message = ConfigFileError(app, e, program, argc, argv)) {
      std::fprintf(stderr, "%s: error: %s\n", program.c_str(), message->c_str());
      return kExitUsage;
    }
    // app.exit prints help and version on stdout, a parse error's message on stderr, nothing for a
    // RuntimeError (its thrower printed the message), and returns CLI11's own code.
    const int code = app.exit(e);
    if (code == static_cast<int>(CLI::ExitCodes::Success)) return kExitOk;
    if (e.get_name() == "RuntimeError") return code;
    return kExitUsage;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program.c_str(), e.what());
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
