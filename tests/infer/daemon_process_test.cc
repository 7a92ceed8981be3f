// End-to-end tests of the real binaries (train_sed, sed_daemon, sed_replay) on loopback:
// online equals offline, signals (SIGTERM, SIGHUP with a corrupt and a good model), bad input
// against a live process. The fixture builds a small synthetic corpus and two small models once.
#include "sedmon/daemon_process.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/client.h"
#include "tests/infer/daemon_test_util.h"
#include "tests/status_testing.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

std::string Bin(const std::string& name) { return std::string(SED_BIN_DIR) + "/" + name; }

std::string ReadFile(const std::string& path) { return ReadTextFile(path); }

int RunTool(const std::vector<std::string>& argv, const std::string& log) {
  auto pid = SpawnLogged(argv, log);
  if (!pid.ok()) {
    ADD_FAILURE() << pid.status().ToString();
    return -1;
  }
  const int rc = WaitExit(*pid);
  if (rc != 0) ADD_FAILURE() << argv[0] << " exited " << rc << ":\n" << ReadFile(log);
  return rc;
}

// The shared daemon child (tools/daemon_process/include/sedmon/daemon_process.h); null, with a test
// failure, when it does not start.
std::unique_ptr<DaemonProcess> StartDaemon(const std::string& model, const std::string& log,
                                           const std::vector<std::string>& extra = {}) {
  auto d = DaemonProcess::Start(Bin("sed_daemon"), model, extra, log, /*timeout_s=*/30);
  if (!d.ok()) {
    ADD_FAILURE() << d.status().ToString();
    return nullptr;
  }
  return std::move(*d);
}

class DaemonProcessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(std::string(SED_BINARY_DIR) + "/test_tmp/daemon_process");
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const std::string log = *dir_ + "/setup.log";
    RunTool({Bin("train_sed"), "corpus", "synth", "--out", *dir_ + "/corpus", "--interactions", "4",
             "--duration-scale", "0.1", "--threads", "1"},
            log);
    for (const char* kind : {"dnn", "lstm"}) {
      RunTool({Bin("train_sed"), "fit",  "--corpus",        *dir_ + "/corpus",
               "--threads",      "1",    "--model",         kind,
               "--max-epochs",   "2",    "--hidden1",       "16",
               "--hidden2",      "8",    "--train-threads", "1",
               "--calibration",  "none", "--out",           *dir_ + "/" + kind + ".pt"},
              log);
    }
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }
  static std::string FirstInteraction() { return Interactions().front(); }
  static std::vector<std::string> Interactions() {
    std::vector<std::string> ids;
    for (const auto& e : fs::directory_iterator(Path("corpus"))) {
      if (e.is_directory()) ids.push_back(e.path().filename().string());
    }
    std::sort(ids.begin(), ids.end());
    if (ids.empty()) ids.push_back("");
    return ids;
  }

  static std::string* dir_;
};
std::string* DaemonProcessTest::dir_ = nullptr;

struct CsvRows {
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
};
CsvRows ReadCsv(const std::string& path) {
  CsvRows out;
  std::ifstream f(path);
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> v;
    std::stringstream ss(l);
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(cell);
    if (!l.empty() && l.back() == ',') v.push_back("");
    return v;
  };
  if (!std::getline(f, line)) return out;
  out.header = split(line);
  while (std::getline(f, line)) {
    auto cells = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < out.header.size() && i < cells.size(); ++i)
      row[out.header[i]] = cells[i];
    out.rows.push_back(row);
  }
  return out;
}

void ExpectOnlineEqualsOffline(const std::string& kind, const std::string& model,
                               const std::string& corpus, const std::string& id,
                               const std::string& dir, const std::vector<std::string>& flags = {}) {
  const std::string offline = dir + "/" + kind + "_" + id + "_offline.csv";
  const std::string online = dir + "/" + kind + "_" + id + "_online.csv";
  const std::string log = dir + "/" + kind + "_" + id + "_online.log";
  ASSERT_EQ(RunTool({Bin("train_sed"), "predict", "--model", model, "--corpus", corpus,
                     "--interaction", id, "--out", offline},
                    log),
            0);
  auto daemon = StartDaemon(model, dir + "/" + kind + "_" + id + "_daemon.log", flags);
  ASSERT_TRUE(daemon);
  ASSERT_EQ(RunTool({Bin("sed_replay"), "--corpus", corpus, "--interaction", id, "--speed", "max",
                     "--connect", "127.0.0.1:" + std::to_string(daemon->port()), "--out", online,
                     "--quiet"},
                    log),
            0);
  const CsvRows off = ReadCsv(offline), on = ReadCsv(online);
  const std::vector<std::string> provenance = {
      "coverage_robot",  "coverage_openface", "coverage_opensmile",
      "coverage_dialog", "partial",           "late_samples"};
  std::vector<std::string> header = {"t", "t_label", "p_sed", "decision", "latency_us"};
  header.insert(header.end(), provenance.begin(), provenance.end());
  EXPECT_EQ(on.header, header);
  ASSERT_GT(off.rows.size(), 10u);
  ASSERT_EQ(on.rows.size(), off.rows.size()) << kind;
  double max_dp = 0;
  for (size_t i = 0; i < on.rows.size(); ++i) {
    EXPECT_NEAR(std::stod(on.rows[i].at("t")), std::stod(off.rows[i].at("t")), 1e-9) << i;
    EXPECT_NEAR(std::stod(on.rows[i].at("t_label")), std::stod(off.rows[i].at("t_label")), 1e-9);
    const double dp =
        std::fabs(std::stod(on.rows[i].at("p_sed")) - std::stod(off.rows[i].at("p_sed")));
    max_dp = std::max(max_dp, dp);
    // What the window was made from: the daemon's provenance equals predict's, field for field.
    for (const std::string& c : provenance)
      EXPECT_EQ(on.rows[i].at(c), off.rows[i].at(c)) << c << i;
  }
  EXPECT_LE(max_dp, 1e-5) << kind;
  std::printf("[online=offline] %s %s: %zu decisions, max |dp| = %.3g\n", kind.c_str(), id.c_str(),
              on.rows.size(), max_dp);
  EXPECT_NE(ReadFile(log).find("summary: " + std::to_string(on.rows.size()) + " decisions"),
            std::string::npos)
      << ReadFile(log);
  daemon->Signal(SIGTERM);
  EXPECT_EQ(daemon->Wait(), 0);
}

TEST_F(DaemonProcessTest, OnlineEqualsOfflineDnn) {
  // Every interaction of the corpus (single-user and multi-party).
  for (const std::string& id : Interactions()) {
    SCOPED_TRACE(id);
    ExpectOnlineEqualsOffline("dnn", Path("dnn.pt"), Path("corpus"), id, *dir_);
  }
}

TEST_F(DaemonProcessTest, OnlineEqualsOfflineLstm) {
  // With two I/O threads: the decisions do not depend on which thread runs a session.
  ExpectOnlineEqualsOffline("lstm", Path("lstm.pt"), Path("corpus"), FirstInteraction(), *dir_,
                            {"--threads", "2"});
}

TEST_F(DaemonProcessTest, SigtermSendsGoodbyeToOpenSessions) {
  auto daemon = StartDaemon(Path("dnn.pt"), Path("sigterm.log"));
  ASSERT_TRUE(daemon);
  Client c;
  std::string error;
  ASSERT_OK(c.Connect("127.0.0.1", daemon->port(), 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage().hello(), 5000));
  for (const auto& m : testing::RobotStream(0, 8, 0.1)) ASSERT_OK(c.Send(m));
  // Wait for a decision so that the samples have been taken in.
  v1::ServerMessage m;
  int decisions = 0;
  while (IsMessage(c.Read(&m, 5000)) && !m.has_decision()) {
  }
  ASSERT_TRUE(m.has_decision());
  ++decisions;
  daemon->Signal(SIGTERM);
  bool shutting_down = false, goodbye = false;
  while (IsMessage(c.Read(&m, 5000))) {
    decisions += m.has_decision();
    if (m.has_error()) shutting_down = m.error().code() == v1::Error::SHUTTING_DOWN;
    if (m.has_goodbye()) goodbye = true;
  }
  EXPECT_TRUE(shutting_down);
  EXPECT_TRUE(goodbye);
  // The last sample (7.9 s) closed blocks 0..13 with the default 0.5 s lateness: windows ending at
  // 10..13; the open blocks are not closed by a SIGTERM.
  EXPECT_EQ(decisions, 14 - 11 + 1);
  EXPECT_EQ(daemon->Wait(), 0);
  const std::string log = ReadFile(Path("sigterm.log"));
  EXPECT_NE(log.find("event=signal signal=SIGTERM action=shutdown"), std::string::npos) << log;
  EXPECT_NE(log.find("event=stopped"), std::string::npos) << log;
}

TEST_F(DaemonProcessTest, SighupReloadKeepsTheOldModelWhenTheNewFileFails) {
  const std::string serve = Path("serve.pt");
  fs::copy_file(Path("dnn.pt"), serve, fs::copy_options::overwrite_existing);
  auto daemon = StartDaemon(serve, Path("sighup.log"));
  ASSERT_TRUE(daemon);
  auto welcome_id = [&]() {
    Client c;
    EXPECT_OK(c.Connect("127.0.0.1", daemon->port(), 2000));
    EXPECT_OK(c.Hello(testing::HelloMessage().hello(), 5000));
    return c.welcome().model_id();
  };
  const std::string dnn_id = welcome_id();
  EXPECT_EQ(dnn_id.rfind("dnn-", 0), 0u) << dnn_id;
  Client old;
  ASSERT_OK(old.Connect("127.0.0.1", daemon->port(), 2000));
  ASSERT_OK(old.Hello(testing::HelloMessage().hello(), 5000));

  std::ofstream(serve, std::ios::trunc) << "not a model";
  daemon->Signal(SIGHUP);
  for (int i = 0; i < 100 && daemon->Log().find("event=reload_failed") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_NE(daemon->Log().find("event=reload_failed"), std::string::npos) << daemon->Log();
  EXPECT_EQ(welcome_id(), dnn_id);

  fs::copy_file(Path("lstm.pt"), serve, fs::copy_options::overwrite_existing);
  daemon->Signal(SIGHUP);
  for (int i = 0; i < 100 && daemon->Log().find("event=reload_ok") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(welcome_id().rfind("lstm-", 0), 0u);
  // The session opened before the reloads still works, with its model.
  for (const auto& m : testing::RobotStream(0, 7, 0.1)) ASSERT_OK(old.Send(m));
  ASSERT_OK(old.SendEnd());
  v1::ServerMessage m;
  int decisions = 0;
  while (IsMessage(old.Read(&m, 5000))) decisions += m.has_decision();
  EXPECT_EQ(decisions, 14 - 11 + 1);
  EXPECT_TRUE(daemon->Alive());
}

TEST_F(DaemonProcessTest, GarbageDoesNotDisturbTheDaemon) {
  auto daemon = StartDaemon(Path("dnn.pt"), Path("garbage.log"));
  ASSERT_TRUE(daemon);
  for (const std::string& junk :
       {std::string("\xff\xff\xff\xff\xff\xff", 6), std::string("\x05hello", 6),
        std::string("\x80\x80\x80\x80\x04", 5), std::string(1000, '\x01')}) {
    Client c;
    ASSERT_OK(c.Connect("127.0.0.1", daemon->port(), 2000));
    ASSERT_OK(c.SendBytes(junk));
    c.ShutdownSend();
    v1::ServerMessage m;
    while (IsMessage(c.Read(&m, 3000))) {
    }
  }
  ASSERT_TRUE(daemon->Alive());
  Client ok;
  ASSERT_OK(ok.Connect("127.0.0.1", daemon->port(), 2000));
  EXPECT_OK(ok.Hello(testing::HelloMessage().hello(), 5000));
}

}  // namespace
}  // namespace sed
