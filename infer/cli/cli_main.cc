#include "sedmon/cli_main.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "sedmon/atomic_file.h"
#include "sedmon/version.h"

namespace sed::cli {
namespace {

constexpr char kPrintConfigFlag[] = "--print-config";

// CLI11's TOML reader, for files written on any editor: a UTF-8 byte order mark before the first
// key (Notepad) and a \r before every \n (CRLF) are dropped, as the corpus CSV lexer drops them,
// instead of becoming part of the first key ("unknown key '\xEF\xBB\xBFmodel'") or of values.
class ConfigFile : public CLI::ConfigTOML {
 public:
  std::vector<CLI::ConfigItem> from_config(std::istream& input) const override {
    std::string text((std::istreambuf_iterator<char>(input)), std::istreambuf_iterator<char>());
    if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);
    text.erase(std::remove(text.begin(), text.end(), '\r'), text.end());
    std::istringstream clean(text);
    return CLI::ConfigTOML::from_config(clean);
  }
};

// The command line ParseFlags was last given, copied (its caller's argv may not outlive it), for
// FlagOrigin. Call from main() only, as the header says.
std::vector<std::string>& LastCommandLine() {
  static std::vector<std::string> args;
  return args;
}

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

// "an integer from 1 to 64" for an option of type INT checked by CLI::Range(1, 64): what a value
// must be, for a value that is not even of the type (CLI11 says "Value two not in range 1 to 64").
// Empty when the value converts (then CLI11's own message is right) or the type is a text.
std::string ExpectedType(const CLI::Option& option, const std::string& value,
                         const std::string& what) {
  const std::string type = option.get_type_name();
  const bool integer = type.rfind("INT", 0) == 0 || type.rfind("UINT", 0) == 0;
  const bool number = integer || type.rfind("FLOAT", 0) == 0;
  if (!number) return "";
  std::string v = value;
  if (v.size() >= 2 && (v.front() == '"' || v.front() == '\'')) v = v.substr(1, v.size() - 2);
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  const bool converts = end != v.c_str() && *end == '\0' && (!integer || x == std::floor(x));
  if (converts) return "";
  std::string expected = integer ? "an integer" : "a number";
  const std::string in_range = " not in range ";
  if (const size_t at = what.find(in_range); at != std::string::npos) {
    expected += " from " + what.substr(at + in_range.size());
  }
  return expected;
}

struct ConfigProblem {
  std::string message;
  int exit_code;
};

// CLI11 reports a bad key or value of a config file as it would a flag's, without the file; this
// puts the file and the key in front, and a file that cannot be read is a runtime error (exit 1)
// with the system's reason. nullopt: e did not come from the --config file.
std::optional<ConfigProblem> ConfigFileError(const CLI::App& app, const CLI::ParseError& e,
                                             const std::string& program, int argc,
                                             const char* const* argv) {
  const CLI::Option* config = app.get_config_ptr();
  if (config == nullptr || config->count() == 0) return std::nullopt;
  const std::string path = config->as<std::string>();
  if (dynamic_cast<const CLI::FileError*>(&e) != nullptr) {
    std::ifstream probe(path);
    const int err = errno;
    return ConfigProblem{"--config " + path + ": cannot read the file: " +
                             (probe ? std::string("unreadable") : std::strerror(err)),
                         kExitRuntimeError};
  }
  std::vector<CLI::ConfigItem> items;
  try {
    items = ConfigFile().from_file(path);
  } catch (const CLI::Error&) {
    return std::nullopt;
  }
  const std::string what = e.what();
  const bool config_error = dynamic_cast<const CLI::ConfigError*>(&e) != nullptr;
  for (const CLI::ConfigItem& item : items) {
    const std::string key = item.fullname();
    if (config_error) {
      if (what == "INI was not able to parse " + key) {
        return ConfigProblem{path + ": unknown key '" + key + "': not a flag of " + program +
                                 " (`" + program + " --print-config` lists the keys)",
                             kExitUsage};
      }
      if (what == key + ": This option is not allowed in a configuration file") {
        return ConfigProblem{path + ": key '" + key + "' may be given on the command line only",
                             kExitUsage};
      }
      continue;
    }
    // A key also on the command line is not read from the file: the error is the command line's.
    const std::string flag = "--" + key;
    if (OnCommandLine(flag, argc, argv)) continue;
    if (what.rfind(flag + ":", 0) == 0 || what.find(": " + flag + " =") != std::string::npos) {
      const std::string value = CLI::detail::ini_join(item.inputs);
      const CLI::Option* option = app.get_option_no_throw(flag);
      const std::string expected = option ? ExpectedType(*option, value, what) : "";
      return ConfigProblem{path + ": key '" + key + "' = " + value + ": " +
                               (expected.empty() ? what : "expected " + expected),
                           kExitUsage};
    }
  }
  return std::nullopt;
}

std::string SubcommandList(const CLI::App& app) {
  std::string list;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    list += (list.empty() ? "" : ", ") + sub->get_name();
  return list;
}

bool HasPositionals(const CLI::App& app) {
  for (const CLI::Option* opt : app.get_options())
    if (opt->get_positional()) return true;
  return false;
}

bool LooksLikeNumber(const std::string& arg) {
  char* end = nullptr;
  std::strtod(arg.c_str(), &end);
  return end != arg.c_str() && *end == '\0';
}

// The command line as CLI11 would walk it, to name what it does not know before what it misses:
// CLI11 checks required flags before it reports an unknown one, and takes an unknown subcommand
// for a stray word ("A subcommand is required"). `command` is set to the subcommand path reached
// ("train_sed cv"). nullopt: every flag and subcommand word is known.
std::optional<std::string> UnknownArgument(const CLI::App& app, const std::string& program,
                                           int argc, const char* const* argv,
                                           std::string* command) {
  const CLI::App* current = &app;
  *command = program;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") break;
    if (arg.size() > 1 && arg[0] == '-' && !LooksLikeNumber(arg)) {
      const std::string name = arg.substr(0, arg.find('='));
      const CLI::Option* opt = nullptr;
      for (const CLI::App* a = current; a != nullptr && opt == nullptr; a = a->get_parent())
        opt = a->get_option_no_throw(name);
      if (opt == nullptr) {
        const std::string subs = SubcommandList(*current);
        return "unknown flag '" + name + "' for `" + *command + "` (`" + *command +
               " --help` lists its flags" + (subs.empty() ? "" : "; subcommands: " + subs) + ")";
      }
      // Its value, unless the next word is a flag (an option whose value is optional: --only).
      if (opt->get_type_size_max() > 0 && arg.find('=') == std::string::npos && i + 1 < argc &&
          std::string(argv[i + 1]).rfind("--", 0) != 0)
        ++i;
      continue;
    }
    const std::vector<const CLI::App*> subs =
        current->get_subcommands([](const CLI::App*) { return true; });
    if (subs.empty()) continue;  // a command's positional value
    const CLI::App* next = nullptr;
    for (const CLI::App* sub : subs)
      if (sub->check_name(arg)) next = sub;
    if (next != nullptr) {
      current = next;
      *command += " " + next->get_name();
      continue;
    }
    if (!HasPositionals(*current)) {
      return "unknown subcommand '" + arg + "' of `" + *command +
             "` (subcommands: " + SubcommandList(*current) + ")";
    }
  }
  // No unknown word; a missing subcommand is named with the list to choose from.
  if (current->get_require_subcommand_min() > 0 &&
      current->get_subcommands([](const CLI::App* a) { return a->parsed(); }).empty()) {
    return "`" + *command + "` needs a subcommand: " + SubcommandList(*current);
  }
  return std::nullopt;
}

}  // namespace

void AddConfigFile(CLI::App& app) {
  app.config_formatter(std::make_shared<ConfigFile>());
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
  LastCommandLine().assign(argv, argv + argc);
  try {
    app.parse(argc, argv);
    if (const CLI::Option* print = app.get_option_no_throw(kPrintConfigFlag);
        print != nullptr && print->count() > 0) {
      std::cout << ConfigFileText(app) << std::flush;
      return kExitOk;
    }
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    if (std::optional<ConfigProblem> problem = ConfigFileError(app, e, program, argc, argv)) {
      std::fprintf(stderr, "%s: error: %s\n", program.c_str(), problem->message.c_str());
      return problem->exit_code;
    }
    // Help and version (exit code Success) go to stdout through app.exit; a RuntimeError's thrower
    // printed its message.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) {
      app.exit(e);
      return kExitOk;
    }
    if (e.get_name() == "RuntimeError") return e.get_exit_code();
    // Every parser message as "<program>: error: ...", what the command line names but the
    // program does not know first.
    std::string command;
    const std::optional<std::string> unknown = UnknownArgument(app, program, argc, argv, &command);
    std::fprintf(stderr, "%s: error: %s\nRun `%s --help` for more information.\n", program.c_str(),
                 unknown ? unknown->c_str() : e.what(), command.c_str());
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

std::string FlagOrigin(const CLI::App& app, const std::string& flag) {
  const CLI::Option* config = app.get_config_ptr();
  std::vector<const char*> argv;
  for (const std::string& arg : LastCommandLine()) argv.push_back(arg.c_str());
  if (config == nullptr || config->count() == 0 ||
      OnCommandLine(flag, static_cast<int>(argv.size()), argv.data()))
    return flag;
  const std::string path = config->as<std::string>();
  try {
    for (const CLI::ConfigItem& item : ConfigFile().from_file(path)) {
      if ("--" + item.fullname() == flag) return path + ": key '" + item.fullname() + "'";
    }
  } catch (const CLI::Error&) {
  }
  return flag;
}

Status CheckOutputs(std::initializer_list<OutputArg> outputs) {
  for (const OutputArg& o : outputs) {
    if (o.path.empty() || (o.path == "-" && !o.folder)) continue;
    Status s = o.folder ? CheckOutputFolder(o.path) : CheckOutputPath(o.path);
    if (!s.ok()) return s.WithContext(o.flag);
  }
  return Status::Ok();
}

std::ostream& TextOut(const std::string& json_path) {
  return json_path == "-" ? std::cerr : std::cout;
}

}  // namespace sed::cli
