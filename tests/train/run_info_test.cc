#include "sedmon/run_info.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <regex>
#include <string>
#include <thread>

#include "sedmon/runtime_info.h"

namespace sed {
namespace {

// The output of a shell command, without its trailing newline ("" when it fails).
std::string Shell(const std::string& command) {
  std::string out;
  if (FILE* p = popen(command.c_str(), "r")) {
    char buf[256];
    while (fgets(buf, sizeof buf, p)) out += buf;
    if (pclose(p) != 0) return "";
  }
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

// The commit compiled in is the source tree's HEAD (the build regenerates it at every build, so a
// test binary built after a commit carries that commit), or "unknown" outside a git checkout.
TEST(RunInfoTest, CommitIsTheSourceTreesHead) {
  const std::string commit = SedmonCommit();
  ASSERT_TRUE(std::regex_match(commit, std::regex("unknown|[0-9a-f]{7,40}(-dirty)?"))) << commit;
  const std::string source = std::string(SED_TEST_DATA_DIR) + "/../..";
  const std::string head = Shell("git -C '" + source + "' rev-parse --short HEAD 2>/dev/null");
  if (head.empty()) {
    EXPECT_EQ(commit, "unknown");
  } else {
    EXPECT_EQ(commit.substr(0, commit.find('-')), head);
  }
}

TEST(RunInfoTest, RecordsWallTimeThreadsCoresAndLoad) {
  const RunStart start = RunStart::Now();
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const nlohmann::json j = RunJson(start, 3);
  EXPECT_EQ(j["commit"], SedmonCommit());
  EXPECT_GE(j["wall_seconds"].get<double>(), 0.03);
  EXPECT_LT(j["wall_seconds"].get<double>(), 30.0);
  EXPECT_EQ(j["train_threads"], 3);
  EXPECT_EQ(j["host_cores"], std::thread::hardware_concurrency());
  EXPECT_TRUE(std::regex_match(j["started_utc"].get<std::string>(),
                               std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")))
      << j["started_utc"];
  for (const char* when : {"start", "end"}) {
    ASSERT_TRUE(j["load_average"][when].is_array()) << j.dump();  // Linux has getloadavg
    ASSERT_EQ(j["load_average"][when].size(), 3u);
    for (const auto& v : j["load_average"][when]) EXPECT_GE(v.get<double>(), 0.0);
  }
  EXPECT_EQ(j["load_average"]["minutes"], nlohmann::json({1, 5, 15}));
  // The BLAS and LibTorch the run used, as DetectRuntime sees them
  // (tests/infer/runtime_info_test.cc).
  const RuntimeInfo rt = DetectRuntime();
  EXPECT_EQ(j["runtime"]["blas"], BlasKindName(rt.blas));
  EXPECT_EQ(j["runtime"]["blas_library"], rt.blas_library);
  EXPECT_EQ(j["runtime"]["blas_config"], rt.blas_config);
  EXPECT_EQ(j["runtime"]["torch"], rt.torch_version);
  EXPECT_FALSE(j["runtime"]["torch"].get<std::string>().empty());
  EXPECT_EQ(j["runtime"]["cell_kernel"], rt.cell_kernel);
}

}  // namespace
}  // namespace sed
