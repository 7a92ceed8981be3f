#include "sedmon/cli_main.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace sed::cli {
namespace {

namespace fs = std::filesystem;

// ParseFlags over an app with one option and one subcommand whose callback does what `action` says.
std::optional<int> Parse(std::vector<const char*> args, const std::string& action = "") {
  CLI::App app{"test"};
  AddVersionFlag(app, "cli_main_test");
  int n = 0;
  app.add_option("--n", n, "A number");
  CLI::App* sub = app.add_subcommand("run", "Runs the action");
  sub->callback([action] {
    if (action == "runtime") throw CLI::RuntimeError(kExitRuntimeError);
    if (action == "usage") throw CLI::RuntimeError(kExitUsage);
    if (action == "throw") throw std::runtime_error("something broke");
  });
  args.insert(args.begin(), "/some/path/cli_main_test");
  return ParseFlags(app, static_cast<int>(args.size()), args.data());
}

TEST(CliMainTest, GoodFlagsGoOn) {
  EXPECT_EQ(Parse({"--n", "3"}), std::nullopt);
  EXPECT_EQ(Parse({"run"}), std::nullopt);
}

TEST(CliMainTest, HelpAndVersionExitZero) {
  EXPECT_EQ(Parse({"--help"}), kExitOk);
  EXPECT_EQ(Parse({"--version"}), kExitOk);
}

// CLI11 gives these 105-114 of its own; the convention is 2 for every one of them.
TEST(CliMainTest, EveryParseErrorIsAUsageError) {
  EXPECT_EQ(Parse({"--no-such-flag"}), kExitUsage);       // ExtrasError
  EXPECT_EQ(Parse({"--n", "three"}), kExitUsage);         // ConversionError
  EXPECT_EQ(Parse({"--n"}), kExitUsage);                  // ArgumentMismatch
  EXPECT_EQ(Parse({"stray", "positional"}), kExitUsage);  // ExtrasError
}

// Every parser message carries the program's prefix; an unknown flag or subcommand word is named
// first, with the subcommands to choose from.
TEST(CliMainTest, ParseErrorsArePrefixedAndNameTheUnknownWordFirst) {
  const std::vector<std::pair<std::vector<const char*>, std::string>> cases = {
      {{"--no-such-flag"},
       "cli_main_test: error: unknown flag '--no-such-flag' for `cli_main_test` "
       "(`cli_main_test --help` lists its flags; subcommands: run)\n"},
      {{"nosuch"},
       "cli_main_test: error: unknown subcommand 'nosuch' of `cli_main_test` (subcommands: "
       "run)\n"},
      {{"run", "--bad=1"},
       "cli_main_test: error: unknown flag '--bad' for `cli_main_test run` (`cli_main_test run "
       "--help` lists its flags)\n"},
      {{"--n", "three"}, "cli_main_test: error: Could not convert: --n = three\n"},
  };
  for (const auto& [args, expected] : cases) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(Parse(args), kExitUsage);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(err.rfind(expected, 0), 0u) << err;
    EXPECT_NE(err.find("--help` for more information."), std::string::npos) << err;
  }
}

TEST(CliMainTest, CheckOutputsNamesTheFlagAndSkipsStdoutAndUnset) {
  const std::string none, dash = "-", missing = "/nonexistent/dir/r.json";
  EXPECT_TRUE(CheckOutputs({{"--json", none}, {"--out", dash}}).ok());
  Status s = CheckOutputs({{"--out", dash}, {"--json", missing}});
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_EQ(s.message().rfind("--json: cannot write " + missing, 0), 0u) << s.message();
  const std::string folder = "/proc/version/plots";  // under a file
  s = CheckOutputs({{"--plots", folder, /*folder=*/true}});
  EXPECT_EQ(s.message().rfind("--plots: ", 0), 0u) << s.message();
  const std::string creatable = (fs::temp_directory_path() / "sed_cli_new" / "plots").string();
  EXPECT_TRUE(CheckOutputs({{"--plots", creatable, /*folder=*/true}}).ok());
  EXPECT_FALSE(fs::exists(creatable));  // checked, not created
}

TEST(CliMainTest, ACallbacksCodeIsKept) {
  EXPECT_EQ(Parse({"run"}, "runtime"), kExitRuntimeError);
  EXPECT_EQ(Parse({"run"}, "usage"), kExitUsage);
}

TEST(CliMainTest, AnyOtherExceptionIsARuntimeError) {
  EXPECT_EQ(Parse({"run"}, "throw"), kExitRuntimeError);
}

TEST(CliMainTest, AReportCarriesItsSchemaVersion) {
  const fs::path path =
      fs::temp_directory_path() / ("sed_cli_main_" + std::to_string(::getpid()) + ".json");
  ASSERT_TRUE(WriteJsonReport(path.string(), {{"auc", 0.5}}).ok());
  nlohmann::json j;
  std::ifstream(path) >> j;
  fs::remove(path);
  EXPECT_EQ(j["schema_version"], kReportSchemaVersion);
  EXPECT_EQ(j["auc"], 0.5);
}

TEST(CliMainTest, AReportThatCannotBeWrittenIsAnError) {
  EXPECT_FALSE(WriteJsonReport("/nonexistent-folder/r.json", {{"auc", 0.5}}).ok());
}

TEST(CliMainTest, TextGoesToStderrWhenTheJsonTakesStdout) {
  EXPECT_EQ(&TextOut("-"), &std::cerr);
  EXPECT_EQ(&TextOut("r.json"), &std::cout);
  EXPECT_EQ(&TextOut(""), &std::cout);
}

// An app with --config (AddConfigFile), its settings read back after ParseFlags.
struct ConfigApp {
  CLI::App app{"configured test"};
  int threads = 1;
  std::string listen = "127.0.0.1:7450";
  std::string model;
  bool verbose = false;
  ConfigApp() {
    AddConfigFile(app);
    app.add_option("--threads", threads, "Threads")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    app.add_option("--listen", listen, "Address")->capture_default_str();
    app.add_option("--model", model, "Model file");
    app.add_flag("--verbose", verbose, "More log");
  }
  std::optional<int> Parse(std::vector<const char*> args) {
    args.insert(args.begin(), "/some/path/configured");
    return ParseFlags(app, static_cast<int>(args.size()), args.data());
  }
};

// A config file in the temporary folder holding text; removed with the object.
struct ConfigFile {
  fs::path path;
  explicit ConfigFile(const std::string& text)
      : path(fs::temp_directory_path() / ("sed_cli_config_" + std::to_string(::getpid()))) {
    std::ofstream(path) << text;
  }
  ~ConfigFile() { fs::remove(path); }
};

TEST(CliConfigTest, TheFileSetsWhatTheCommandLineDoesNot) {
  ConfigFile file("# a comment\nthreads = 3\nlisten = \"0.0.0.0:1\"\nverbose = true\n");
  ConfigApp c;
  EXPECT_EQ(c.Parse({"--config", file.path.c_str(), "--threads", "5"}), std::nullopt);
  EXPECT_EQ(c.threads, 5);
  EXPECT_EQ(c.listen, "0.0.0.0:1");
  EXPECT_TRUE(c.verbose);
}

TEST(CliConfigTest, WithoutConfigNoFileIsRead) {
  ConfigApp c;
  EXPECT_EQ(c.Parse({}), std::nullopt);
  EXPECT_EQ(c.app.get_config_ptr()->count(), 0u);
  EXPECT_EQ(c.threads, 1);
}

TEST(CliConfigTest, BadKeysAndValuesAreUsageErrorsNamingFileAndKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"thread = 3\n",
       ": unknown key 'thread': not a flag of configured (`configured --print-config` lists "
       "the keys)"},
      {"threads = 100\n", ": key 'threads' = 100: --threads: Value 100 not in range 1 to 64"},
      {"verbose = maybe\n", ": key 'verbose' = \"maybe\": Could not convert: --verbose = maybe"},
      {"config = \"x\"\n", ": key 'config' may be given on the command line only"},
  };
  for (const auto& [text, expected] : cases) {
    ConfigFile file(text);
    ConfigApp c;
    testing::internal::CaptureStderr();
    EXPECT_EQ(c.Parse({"--config", file.path.c_str()}), kExitUsage) << text;
    EXPECT_EQ(testing::internal::GetCapturedStderr(),
              "configured: error: " + file.path.string() + expected + "\n")
        << text;
  }
}

// A file that cannot be read is a runtime error (1) with the system's reason, not a usage error.
TEST(CliConfigTest, AnUnreadableFileIsARuntimeErrorWithTheReason) {
  ConfigApp c;
  testing::internal::CaptureStderr();
  EXPECT_EQ(c.Parse({"--config", "/nonexistent/x.conf"}), kExitRuntimeError);
  EXPECT_EQ(testing::internal::GetCapturedStderr(),
            "configured: error: --config /nonexistent/x.conf: cannot read the file: No such file "
            "or directory\n");
}

TEST(CliConfigTest, AByteOrderMarkAndCrlfLinesAreAccepted) {
  ConfigFile file("\xEF\xBB\xBFthreads = 3\r\nlisten = \"0.0.0.0:1\"\r\nverbose = true\r\n");
  ConfigApp c;
  EXPECT_EQ(c.Parse({"--config", file.path.c_str()}), std::nullopt);
  EXPECT_EQ(c.threads, 3);
  EXPECT_EQ(c.listen, "0.0.0.0:1");
  EXPECT_TRUE(c.verbose);
}

// "threads = two" is not a number at all: the type and range are what the user needs, not
// CLI11's "Value two not in range 1 to 64".
TEST(CliConfigTest, ATypeErrorSaysTheTypeExpected) {
  ConfigFile file("threads = two\n");
  ConfigApp c;
  testing::internal::CaptureStderr();
  EXPECT_EQ(c.Parse({"--config", file.path.c_str()}), kExitUsage);
  EXPECT_EQ(testing::internal::GetCapturedStderr(),
            "configured: error: " + file.path.string() +
                ": key 'threads' = \"two\": expected an integer from 1 to 64\n");
}

// A value main() rejects after parsing is named where it came from: the file and key, or the flag.
TEST(CliConfigTest, FlagOriginNamesTheFileAndKeyOrTheFlag) {
  ConfigFile file("listen = \"nowhere\"\n");
  ConfigApp c;
  ASSERT_EQ(c.Parse({"--config", file.path.c_str()}), std::nullopt);
  EXPECT_EQ(FlagOrigin(c.app, "--listen"), file.path.string() + ": key 'listen'");
  EXPECT_EQ(FlagOrigin(c.app, "--threads"), "--threads");  // not in the file
  ConfigApp d;
  ASSERT_EQ(d.Parse({"--config", file.path.c_str(), "--listen", "a:1"}), std::nullopt);
  EXPECT_EQ(FlagOrigin(d.app, "--listen"), "--listen");
}

TEST(CliConfigTest, PrintConfigListsEverySettingAndReadsBack) {
  ConfigApp c;
  testing::internal::CaptureStdout();
  EXPECT_EQ(c.Parse({"--print-config", "--threads", "4"}), kExitOk);
  const std::string text = testing::internal::GetCapturedStdout();
  EXPECT_EQ(text.find("# configured test\n"), 0u);
  EXPECT_NE(text.find("\n# Threads\nthreads = 4\n"), std::string::npos);
  EXPECT_NE(text.find("\n# Address\n# listen = \"127.0.0.1:7450\"\n"), std::string::npos);
  EXPECT_NE(text.find("\n# model =\n"), std::string::npos);
  EXPECT_NE(text.find("\n# verbose = false\n"), std::string::npos);
  EXPECT_EQ(text.find("print-config ="), std::string::npos);  // actions are not settings
  EXPECT_EQ(text.find("config ="), std::string::npos);
  ConfigFile file(text);
  ConfigApp again;
  EXPECT_EQ(again.Parse({"--config", file.path.c_str()}), std::nullopt);
  EXPECT_EQ(again.threads, 4);
  EXPECT_EQ(again.listen, "127.0.0.1:7450");
}

}  // namespace
}  // namespace sed::cli
