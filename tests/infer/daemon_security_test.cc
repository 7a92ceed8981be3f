// The daemon's security flags against the real binaries (sed_daemon, sed_replay) on loopback:
// --auth-token-file (errors, the token required, reloaded on SIGHUP, never logged), the warning for
// a listen address beyond loopback, --max-sessions-per-peer, and TLS (--tls-cert, --tls-key,
// --tls-client-ca; sed_replay --tls-ca) with a throwaway CA made by tests/data/tls/
// make_test_pki.sh. docs/security.md.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/client.h"
#include "sedmon/daemon_process.h"
#include "tests/infer/daemon_test_util.h"
#include "tests/status_testing.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

std::string Bin(const std::string& name) { return std::string(SED_BIN_DIR) + "/" + name; }

std::string ReadFile(const std::string& path) { return ReadTextFile(path); }

int RunTool(const std::vector<std::string>& argv, const std::string& log) {
  auto pid = SpawnLogged(argv, log);
  return pid.ok() ? WaitExit(*pid) : -1;
}

void WriteFile(const std::string& path, const std::string& text, mode_t mode = 0600) {
  fs::remove(path);
  std::ofstream(path, std::ios::binary) << text;
  ::chmod(path.c_str(), mode);
}

// A sed_daemon child (tools/daemon_process/include/sedmon/daemon_process.h) that fails the test
// when it does not start.
class Daemon {
 public:
  Daemon(const std::string& model, const std::string& log, std::vector<std::string> extra = {},
         const std::string& listen = "127.0.0.1:0") {
    auto d = DaemonProcess::Start(Bin("sed_daemon"), model, extra, log, /*timeout_s=*/20, listen);
    if (d.ok()) {
      daemon_ = std::move(*d);
    } else {
      ADD_FAILURE() << "sed_daemon did not start: " << d.status().ToString();
    }
  }
  uint16_t port() const { return daemon_ ? daemon_->port() : 0; }
  int Stop() { return daemon_ ? daemon_->Stop() : -1; }
  void Hup() const {
    if (daemon_) daemon_->Signal(SIGHUP);
  }
  std::string Log() const { return daemon_ ? daemon_->Log() : ""; }
  // Waits until the log holds `what` (true) or 5 s pass.
  bool WaitForLog(const std::string& what) const {
    for (int i = 0; i < 100; ++i) {
      if (Log().find(what) != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

 private:
  std::unique_ptr<DaemonProcess> daemon_;
};

class DaemonSecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(std::string(SED_BINARY_DIR) + "/test_tmp/daemon_security");
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const std::string log = *dir_ + "/setup.log";
    ASSERT_EQ(RunTool({Bin("train_sed"), "corpus", "synth", "--out", *dir_ + "/corpus",
                       "--interactions", "2", "--duration-scale", "0.1", "--threads", "1"},
                      log),
              0)
        << ReadFile(log);
    ASSERT_EQ(RunTool({Bin("train_sed"), "fit",  "--corpus",        *dir_ + "/corpus",
                       "--threads",      "1",    "--model",         "dnn",
                       "--max-epochs",   "1",    "--hidden1",       "8",
                       "--hidden2",      "4",    "--train-threads", "1",
                       "--calibration",  "none", "--out",           *dir_ + "/dnn.pt"},
                      log),
              0)
        << ReadFile(log);
    ASSERT_EQ(
        std::system(
            (std::string(SED_TEST_DATA_DIR) + "/tls/make_test_pki.sh " + *dir_ + "/pki").c_str()),
        0);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Pki(const std::string& name) { return *dir_ + "/pki/" + name; }
  static std::vector<std::string> TlsFlags() {
    return {"--tls-cert", Pki("server.pem"), "--tls-key", Pki("server.key")};
  }
  // sed_replay of the first interaction at --speed max; returns the CSV rows' p_sed, and the
  // summary line in *summary.
  static std::vector<std::string> Replay(uint16_t port, const std::vector<std::string>& flags,
                                         const std::string& name, std::string* summary) {
    const std::string out = Path(name + ".csv"), log = Path(name + "_replay.log");
    fs::remove(out);
    fs::remove(log);
    std::vector<std::string> argv = {Bin("sed_replay"),
                                     "--corpus",
                                     Path("corpus"),
                                     "--interaction",
                                     FirstInteraction(),
                                     "--speed",
                                     "max",
                                     "--connect",
                                     "127.0.0.1:" + std::to_string(port),
                                     "--out",
                                     out,
                                     "--quiet"};
    argv.insert(argv.end(), flags.begin(), flags.end());
    EXPECT_EQ(RunTool(argv, log), 0) << ReadFile(log);
    const std::string text = ReadFile(log);
    const size_t at = text.find("summary: ");
    *summary = at == std::string::npos ? "" : text.substr(at, text.find('\n', at) - at);
    std::vector<std::string> p;
    std::ifstream f(out);
    std::string line;
    std::getline(f, line);  // header
    while (std::getline(f, line)) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      std::string cell;
      while (std::getline(ss, cell, ',')) cells.push_back(cell);
      if (cells.size() >= 4)
        p.push_back(cells[0] + "," + cells[1] + "," + cells[2] + "," + cells[3]);
    }
    return p;
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }
  static std::string Model() { return Path("dnn.pt"); }
  static std::string FirstInteraction() {
    std::vector<std::string> ids;
    for (const auto& e : fs::directory_iterator(Path("corpus"))) {
      if (e.is_directory()) ids.push_back(e.path().filename().string());
    }
    std::sort(ids.begin(), ids.end());
    return ids.empty() ? "" : ids.front();
  }
  // A fresh random token, so that finding it in a log cannot be a coincidence.
  static std::string RandomToken() {
    std::random_device rd;
    std::mt19937_64 g(rd());
    char buf[40];
    std::snprintf(buf, sizeof buf, "tok-%016llx%08llx", static_cast<unsigned long long>(g()),
                  static_cast<unsigned long long>(g() & 0xffffffffu));
    return buf;
  }
  // Connects and says hello with `token`; "" on welcome, else the error.
  static std::string TryHello(uint16_t port, const std::string& token) {
    ClientOptions o;
    o.auth_token = token;
    Client c(o);
    if (const Status s = c.Connect("127.0.0.1", port, 2000); !s.ok()) return s.message();
    const Status s = c.Hello(testing::HelloMessage().hello(), 5000);
    return s.ok() ? "" : s.message();
  }

  static std::string* dir_;
};
std::string* DaemonSecurityTest::dir_ = nullptr;

TEST_F(DaemonSecurityTest, BadTokenFileExitsTwoNamingTheFile) {
  const std::string empty = Path("empty.token"), open = Path("open.token"),
                    missing = Path("missing.token");
  WriteFile(empty, "\n");
  WriteFile(open, "tok-readable-by-all\n", 0644);
  fs::remove(missing);
  for (const auto& [file, why] :
       std::vector<std::pair<std::string, std::string>>{{empty, "empty (expected one line"},
                                                        {open, "chmod 600 " + open},
                                                        {missing, "No such file"}}) {
    const std::string log = Path("bad_token.log");
    fs::remove(log);
    EXPECT_EQ(RunTool({Bin("sed_daemon"), "--model", Model(), "--listen", "127.0.0.1:0",
                       "--auth-token-file", file},
                      log),
              2)
        << file;
    const std::string text = ReadFile(log);
    EXPECT_NE(text.find("--auth-token-file: token file " + file), std::string::npos) << text;
    EXPECT_NE(text.find(why), std::string::npos) << text;
    EXPECT_EQ(text.find("tok-readable-by-all"), std::string::npos) << text;
    EXPECT_EQ(text.find("event=listening"), std::string::npos) << text;
  }
}

TEST_F(DaemonSecurityTest, TokenIsRequiredReloadedOnSighupAndNeverLogged) {
  const std::string token = RandomToken(), wrong = token + "x", next = RandomToken();
  const std::string file = Path("daemon.token");
  WriteFile(file, token + "\n");
  setenv("SED_LOG_LEVEL", "debug", 1);  // the most the daemon ever logs
  Daemon daemon(Model(), Path("token.log"), {"--auth-token-file", file});
  unsetenv("SED_LOG_LEVEL");
  ASSERT_GT(daemon.port(), 0);
  EXPECT_NE(daemon.Log().find("auth=token"), std::string::npos) << daemon.Log();

  EXPECT_NE(TryHello(daemon.port(), "").find("UNAUTHENTICATED"), std::string::npos);
  EXPECT_NE(TryHello(daemon.port(), wrong).find("UNAUTHENTICATED"), std::string::npos);
  EXPECT_EQ(TryHello(daemon.port(), token), "");

  // sed_replay reads the same file and streams a whole interaction.
  const std::string connect = "127.0.0.1:" + std::to_string(daemon.port());
  const std::string replay_log = Path("token_replay.log");
  fs::remove(replay_log);
  EXPECT_EQ(
      RunTool({Bin("sed_replay"), "--corpus", Path("corpus"), "--interaction", FirstInteraction(),
               "--speed", "max", "--connect", connect, "--quiet", "--auth-token-file", file},
              replay_log),
      0)
      << ReadFile(replay_log);
  EXPECT_NE(ReadFile(replay_log).find("summary: "), std::string::npos) << ReadFile(replay_log);
  EXPECT_NE(RunTool({Bin("sed_replay"), "--corpus", Path("corpus"), "--interaction",
                     FirstInteraction(), "--speed", "max", "--connect", connect, "--quiet"},
                    replay_log),
            0);
  EXPECT_NE(ReadFile(replay_log).find("UNAUTHENTICATED"), std::string::npos);

  // SIGHUP: the new token opens sessions, the old one no longer does.
  WriteFile(file, next + "\n");
  daemon.Hup();
  ASSERT_TRUE(daemon.WaitForLog("what=\"auth token\"")) << daemon.Log();
  EXPECT_NE(TryHello(daemon.port(), token).find("UNAUTHENTICATED"), std::string::npos);
  EXPECT_EQ(TryHello(daemon.port(), next), "");
  // A reload that fails (the file now readable by others) keeps the token in force.
  WriteFile(file, RandomToken() + "\n", 0644);
  daemon.Hup();
  ASSERT_TRUE(daemon.WaitForLog("event=reload_failed path=" + file)) << daemon.Log();
  EXPECT_EQ(TryHello(daemon.port(), next), "");

  EXPECT_EQ(daemon.Stop(), 0);
  const std::string log = daemon.Log();
  EXPECT_NE(log.find("event=hello"), std::string::npos) << log;
  EXPECT_NE(log.find("code=UNAUTHENTICATED"), std::string::npos) << log;
  for (const std::string& secret : {token, next}) {
    EXPECT_EQ(log.find(secret.substr(4)), std::string::npos) << "token in the log:\n" << log;
  }
}

TEST_F(DaemonSecurityTest, ListeningBeyondLoopbackWithoutATokenWarns) {
  {
    Daemon open(Model(), Path("any.log"), {}, "0.0.0.0:0");
    ASSERT_GT(open.port(), 0);
    const std::string log = open.Log();
    EXPECT_NE(log.find("level=warn event=insecure_listen address=0.0.0.0:"), std::string::npos)
        << log;
    EXPECT_EQ(TryHello(open.port(), ""), "");
  }
  {
    Daemon loopback(Model(), Path("loopback.log"));
    ASSERT_GT(loopback.port(), 0);
    EXPECT_EQ(loopback.Log().find("insecure_listen"), std::string::npos) << loopback.Log();
  }
  const std::string file = Path("any.token");
  WriteFile(file, RandomToken() + "\n");
  {
    Daemon clear(Model(), Path("any_token.log"), {"--auth-token-file", file}, "0.0.0.0:0");
    ASSERT_GT(clear.port(), 0);
    EXPECT_NE(clear.Log().find("in clear"), std::string::npos) << clear.Log();
  }
  {
    std::vector<std::string> flags = TlsFlags();
    flags.insert(flags.end(), {"--auth-token-file", file});
    Daemon guarded(Model(), Path("any_tls.log"), flags, "0.0.0.0:0");
    ASSERT_GT(guarded.port(), 0);
    EXPECT_EQ(guarded.Log().find("insecure_listen"), std::string::npos) << guarded.Log();
  }
}

TEST_F(DaemonSecurityTest, MaxSessionsPerPeerFlagIsCrossed) {
  Daemon daemon(Model(), Path("per_peer.log"), {"--max-sessions-per-peer", "1"});
  ASSERT_GT(daemon.port(), 0);
  EXPECT_NE(daemon.Log().find("max_sessions_per_peer=1"), std::string::npos);
  Client first;
  ASSERT_OK(first.Connect("127.0.0.1", daemon.port(), 2000));
  ASSERT_OK(first.Hello(testing::HelloMessage().hello(), 5000));
  const std::string second = TryHello(daemon.port(), "");
  EXPECT_NE(second.find("RESOURCE_EXHAUSTED"), std::string::npos) << second;
  EXPECT_NE(second.find("--max-sessions-per-peer"), std::string::npos) << second;
  EXPECT_TRUE(daemon.WaitForLog("event=connection_rejected")) << daemon.Log();
}

TEST_F(DaemonSecurityTest, ReplayOverTlsGetsThePlainDecisions) {
  Daemon plain(Model(), Path("plain.log"));
  const std::string file = Path("tls.token");
  WriteFile(file, RandomToken() + "\n");
  std::vector<std::string> flags = TlsFlags();
  flags.insert(flags.end(), {"--auth-token-file", file});
  Daemon tls(Model(), Path("tls.log"), flags);
  ASSERT_GT(plain.port(), 0);
  ASSERT_GT(tls.port(), 0);
  EXPECT_NE(tls.Log().find("auth=token tls=on"), std::string::npos) << tls.Log();
  std::string plain_summary, tls_summary;
  const auto expected = Replay(plain.port(), {}, "replay_plain", &plain_summary);
  const auto got = Replay(tls.port(), {"--tls-ca", Pki("ca.pem"), "--auth-token-file", file},
                          "replay_tls", &tls_summary);
  ASSERT_GT(expected.size(), 10u);
  EXPECT_EQ(got, expected);  // t, t_label, p_sed, label: the same text
  std::printf("[plain] %s\n[tls]   %s\n", plain_summary.c_str(), tls_summary.c_str());
  EXPECT_NE(tls.Log().find("transport=tls"), std::string::npos);

  // A plain replayer on the TLS port, and a TLS one with the wrong CA, fail and say so.
  std::string ignored;
  const std::string log = Path("replay_bad.log");
  for (const auto& [extra, why] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--auth-token-file", file}, "closed the connection before its welcome"},
           {{"--auth-token-file", file, "--tls-ca", Pki("other_ca.pem")},
            "certificate verify failed"}}) {
    fs::remove(log);
    std::vector<std::string> argv = {Bin("sed_replay"),
                                     "--corpus",
                                     Path("corpus"),
                                     "--interaction",
                                     FirstInteraction(),
                                     "--connect",
                                     "127.0.0.1:" + std::to_string(tls.port()),
                                     "--quiet"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    EXPECT_EQ(RunTool(argv, log), 1);
    EXPECT_NE(ReadFile(log).find(why), std::string::npos) << ReadFile(log);
  }
  ASSERT_TRUE(tls.WaitForLog("event=tls_handshake_failed conn=")) << tls.Log();
  EXPECT_NE(tls.Log().find("peer=127.0.0.1:"), std::string::npos);
  EXPECT_EQ(tls.Stop(), 0);
  EXPECT_EQ(plain.Stop(), 0);
}

TEST_F(DaemonSecurityTest, MutualTlsReplay) {
  std::vector<std::string> flags = TlsFlags();
  flags.insert(flags.end(), {"--tls-client-ca", Pki("ca.pem")});
  Daemon daemon(Model(), Path("mtls.log"), flags);
  ASSERT_GT(daemon.port(), 0);
  EXPECT_NE(daemon.Log().find("tls=mutual"), std::string::npos) << daemon.Log();
  std::string summary;
  EXPECT_GT(Replay(daemon.port(),
                   {"--tls-ca", Pki("ca.pem"), "--tls-cert", Pki("client.pem"), "--tls-key",
                    Pki("client.key")},
                   "replay_mtls", &summary)
                .size(),
            10u);
  const std::string log = Path("replay_mtls_anonymous.log");
  fs::remove(log);
  EXPECT_EQ(RunTool({Bin("sed_replay"), "--corpus", Path("corpus"), "--interaction",
                     FirstInteraction(), "--connect", "127.0.0.1:" + std::to_string(daemon.port()),
                     "--quiet", "--tls-ca", Pki("ca.pem")},
                    log),
            1)
      << ReadFile(log);
}

TEST_F(DaemonSecurityTest, BadTlsFlagsExitTwo) {
  const std::string log = Path("bad_tls.log");
  for (const auto& [flags, why] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--tls-cert", Pki("server.pem")}, "go together"},
           {{"--tls-client-ca", Pki("ca.pem")}, "go together"},
           {{"--tls-cert", Pki("nope.pem"), "--tls-key", Pki("server.key")},
            "--tls-cert " + Pki("nope.pem") + ": No such file"},
           {{"--tls-cert", Pki("server.pem"), "--tls-key", Pki("client.key")}, "does not match"}}) {
    fs::remove(log);
    std::vector<std::string> argv = {Bin("sed_daemon"), "--model", Model(), "--listen",
                                     "127.0.0.1:0"};
    argv.insert(argv.end(), flags.begin(), flags.end());
    EXPECT_EQ(RunTool(argv, log), 2) << flags[0];
    EXPECT_NE(ReadFile(log).find(why), std::string::npos) << ReadFile(log);
  }
}

}  // namespace
}  // namespace sed
