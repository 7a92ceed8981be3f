#include "infer/cli_main.h"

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

}  // namespace
}  // namespace sed::cli
