#include "sedmon/torchscript_export.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <vector>

#include "networks.h"
#include "sedmon/atomic_file.h"
#include "tests/scratch_mount.h"

extern char** environ;

namespace sed::models {
namespace {

namespace fs = std::filesystem;

#define ASSERT_OK(expr)                    \
  do {                                     \
    const ::sed::Status s_ = (expr);       \
    ASSERT_TRUE(s_.ok()) << s_.ToString(); \
  } while (0)

class ExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sed_models_export_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// A model with every parameter perturbed (biases too), so that no term of the forward is zero.
TrainedModel RandomModel(ModelKind kind, int t, HyperParams hp = {}) {
  hp.seed = 17;
  auto m = TrainedModel::Create(kind, hp, t, 96);
  EXPECT_TRUE(m.ok());
  torch::NoGradGuard g;
  for (auto& p : m->net().parameters()) p.add_(0.2 * torch::randn_like(p));
  m->set_temperature(1.7);
  return std::move(m).value();
}

// A window of `blocks` blocks (eta 0), as the export requires the ModelInfo's to be the model's.
ModelInfo InfoFor(int blocks) {
  ModelInfo info;
  info.spec = WindowSpec{(blocks - 1) * sed::kBlockSeconds, 0.0};
  return info;
}

Normalizer RandomNorm() { return {torch::randn({96}), torch::rand({96}) + 0.5}; }

torch::Tensor RawWindows(int64_t n, int t, const Normalizer& norm) {
  auto x = torch::randn({n, t, 96}) * norm.stddev + norm.mean;
  return torch::where(torch::rand({n, t, 96}).lt(0.1), torch::full({}, NAN), x);
}

torch::Tensor Normalise(const torch::Tensor& raw, const Normalizer& norm) {
  auto x = torch::where(torch::isnan(raw), norm.mean, raw);
  return (x - norm.mean) / norm.stddev;
}

TEST_F(ExportTest, ExportedModelEqualsTheModelInMemory) {
  torch::manual_seed(1);
  for (ModelKind k : {ModelKind::kLogReg, ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    for (int t : {1, 3, 11}) {
      SCOPED_TRACE(std::string(ModelKindName(k)) + " T=" + std::to_string(t));
      auto m = RandomModel(k, t);
      auto norm = RandomNorm();
      const std::string path = Path(std::string(ModelKindName(k)) + std::to_string(t) + ".pt");
      ASSERT_OK(ExportTorchScript(m, norm, InfoFor(t), path));
      EXPECT_FALSE(fs::exists(sed::TempPathFor(path)));
      auto loaded = LoadModelFile(path);
      ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
      EXPECT_EQ(loaded->info.kind, ModelKindName(k));
      EXPECT_EQ(loaded->info.spec.tau, (t - 1) * 0.5);
      EXPECT_EQ(loaded->info.window_blocks, t);
      EXPECT_NEAR(loaded->info.temperature, 1.7, 1e-12);
      EXPECT_EQ(loaded->info.architecture.activation, m.params().activation);
      EXPECT_EQ(loaded->info.parameters.size(), m.NamedParameters().size());
      auto raw = RawWindows(64, t, norm);
      auto p = loaded->Predict(raw);
      ASSERT_TRUE(p.ok()) << p.status().ToString();
      auto expected = m.PredictProba(Normalise(raw, norm));
      EXPECT_LE((*p - expected).abs().max().item<double>(), 1e-5);
      // The weights are readable by name for the Eigen fast path.
      for (auto& [name, value] : m.NamedParameters()) {
        EXPECT_TRUE(torch::equal(loaded->module.attr(name).toTensor(), value)) << name;
      }
    }
  }
}

TEST_F(ExportTest, TanhAndAnOutputLayer) {
  HyperParams hp;
  hp.activation = "tanh";
  hp.hidden2 = 3;
  for (ModelKind k : {ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    auto m = RandomModel(k, 4, hp);
    auto norm = RandomNorm();
    ASSERT_OK(ExportTorchScript(m, norm, InfoFor(4), Path("m.pt")));
    auto loaded = LoadModelFile(Path("m.pt"));
    ASSERT_TRUE(loaded.ok());
    auto raw = RawWindows(16, 4, norm);
    auto p = loaded->Predict(raw);
    ASSERT_TRUE(p.ok());
    EXPECT_LE((*p - m.PredictProba(Normalise(raw, norm))).abs().max().item<double>(), 1e-5);
  }
}

TEST_F(ExportTest, MissingValuesAreImputedWithTheTrainingMean) {
  auto m = RandomModel(ModelKind::kLstm, 3);
  auto norm = RandomNorm();
  ASSERT_OK(ExportTorchScript(m, norm, InfoFor(3), Path("m.pt")));
  auto loaded = LoadModelFile(Path("m.pt"));
  ASSERT_TRUE(loaded.ok());
  auto all_nan = torch::full({2, 3, 96}, NAN);
  auto p = loaded->Predict(all_nan);
  ASSERT_TRUE(p.ok());
  EXPECT_FALSE(torch::isnan(*p).any().item<bool>());
  auto at_mean = m.PredictProba(torch::zeros({2, 3, 96}));
  EXPECT_LE((*p - at_mean).abs().max().item<double>(), 1e-6);
  auto mean = loaded->Predict(norm.mean.expand({2, 3, 96}));
  EXPECT_LE((*p - *mean).abs().max().item<double>(), 1e-6);
}

TEST_F(ExportTest, WrongShapeIsAStatus) {
  auto m = RandomModel(ModelKind::kGru, 3);
  ASSERT_OK(ExportTorchScript(m, RandomNorm(), InfoFor(3), Path("m.pt")));
  auto loaded = LoadModelFile(Path("m.pt"));
  ASSERT_TRUE(loaded.ok());
  auto bad = loaded->Predict(torch::zeros({2, 4, 96}));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("[batch, 3, 96]"), std::string::npos)
      << bad.status().ToString();
}

TEST_F(ExportTest, AModelInfoThatIsNotTheModelsIsRejected) {
  auto m = RandomModel(ModelKind::kDnn, 3);
  const Status wrong_window = ExportTorchScript(m, RandomNorm(), InfoFor(4), Path("m.pt"));
  ASSERT_FALSE(wrong_window.ok());
  EXPECT_NE(wrong_window.message().find("the model's window has 3 blocks"), std::string::npos)
      << wrong_window.message();
  ModelInfo foreign = InfoFor(3);
  foreign.format = "onnx";
  const Status bad_format = ExportTorchScript(m, RandomNorm(), foreign, Path("m.pt"));
  ASSERT_FALSE(bad_format.ok());
  EXPECT_NE(bad_format.message().find("format 'onnx'"), std::string::npos) << bad_format.message();
  EXPECT_FALSE(fs::exists(Path("m.pt")));
}

TEST_F(ExportTest, BadNormalizerIsRejected) {
  auto m = RandomModel(ModelKind::kDnn, 1);
  Normalizer zero_std{torch::zeros({96}), torch::zeros({96})};
  EXPECT_FALSE(ExportTorchScript(m, zero_std, InfoFor(1), Path("m.pt")).ok());
  Normalizer short_mean{torch::zeros({95}), torch::ones({95})};
  EXPECT_FALSE(ExportTorchScript(m, short_mean, InfoFor(1), Path("m.pt")).ok());
  EXPECT_FALSE(fs::exists(Path("m.pt")));
}

TEST_F(ExportTest, CorruptTruncatedOrForeignFilesAreErrors) {
  auto missing = LoadModelFile(Path("none.pt"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("none.pt"), std::string::npos);

  { std::ofstream(Path("garbage.pt")) << "this is not a zip file"; }
  auto garbage = LoadModelFile(Path("garbage.pt"));
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.status().message().find("garbage.pt"), std::string::npos);

  auto m = RandomModel(ModelKind::kLstm, 3);
  ASSERT_OK(ExportTorchScript(m, RandomNorm(), InfoFor(3), Path("good.pt")));
  std::string bytes;
  {
    std::ifstream in(Path("good.pt"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  for (size_t len : {size_t{0}, size_t{10}, bytes.size() / 2, bytes.size() - 30}) {
    { std::ofstream(Path("cut.pt"), std::ios::binary) << bytes.substr(0, len); }
    EXPECT_FALSE(LoadModelFile(Path("cut.pt")).ok()) << "prefix of " << len << " bytes";
  }

  torch::jit::Module foreign("__torch__.Foreign");
  foreign.define("def forward(self, x):\n    return x\n");
  foreign.save(Path("foreign.pt"));
  auto f = LoadModelFile(Path("foreign.pt"));
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("metadata.json"), std::string::npos);
}

TEST_F(ExportTest, FailedExportLeavesThePreviousFileIntact) {
  auto a = RandomModel(ModelKind::kDnn, 2);
  auto b = RandomModel(ModelKind::kLstm, 2);
  auto norm = RandomNorm();
  const std::string path = Path("model.pt");
  ASSERT_OK(ExportTorchScript(a, norm, InfoFor(2), path));
  const auto size = fs::file_size(path);

  auto missing_dir = ExportTorchScript(b, norm, InfoFor(2), Path("no/such/folder/model.pt"));
  ASSERT_FALSE(missing_dir.ok());
  EXPECT_EQ(missing_dir.code(), StatusCode::kIoError);
  EXPECT_NE(missing_dir.message().find("no/such/folder/model.pt.tmp"), std::string::npos);
  EXPECT_NE(missing_dir.message().find("No such file or directory"), std::string::npos);

  // The temporary cannot be created (a folder is in its way): the old model stays.
  fs::create_directory(sed::TempPathFor(path));
  auto blocked = ExportTorchScript(b, norm, InfoFor(2), path);
  ASSERT_FALSE(blocked.ok());
  EXPECT_NE(blocked.message().find(sed::TempPathFor(path)), std::string::npos);
  fs::remove(sed::TempPathFor(path));
  EXPECT_EQ(fs::file_size(path), size);
  auto still = LoadModelFile(path);
  ASSERT_TRUE(still.ok());
  EXPECT_EQ(still->info.kind, "dnn");

  if (::geteuid() != 0) {  // root ignores permissions
    fs::create_directory(Path("ro"));
    ASSERT_OK(ExportTorchScript(a, norm, InfoFor(2), Path("ro/model.pt")));
    fs::permissions(Path("ro"), fs::perms::owner_read | fs::perms::owner_exec);
    auto ro = ExportTorchScript(b, norm, InfoFor(2), Path("ro/model.pt"));
    fs::permissions(Path("ro"), fs::perms::owner_all);
    ASSERT_FALSE(ro.ok());
    EXPECT_NE(ro.message().find("Permission denied"), std::string::npos);
    EXPECT_EQ(LoadModelFile(Path("ro/model.pt"))->info.kind, "dnn");
  }
}

using ::sed::testing::FileBytes;
using ::sed::testing::ScratchMount;

// The one check of FailedExportLeavesThePreviousFileIntact that root skips (permissions do not
// stop root; a read-only filesystem does).
TEST_F(ExportTest, ExportIntoAReadOnlyFolderFailsNamingThePathAndKeepsTheOldModel) {
  ScratchMount ro(Path("ro"), "size=4m");
  if (!ro.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << ro.error() << ")";
  auto norm = RandomNorm();
  const std::string path = Path("ro/model.pt");
  ASSERT_OK(ExportTorchScript(RandomModel(ModelKind::kDnn, 2), norm, InfoFor(2), path));
  const std::string before = FileBytes(path);
  ASSERT_TRUE(ro.RemountReadOnly()) << std::strerror(errno);
  const Status s = ExportTorchScript(RandomModel(ModelKind::kLstm, 2), norm, InfoFor(2), path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("Read-only file system"), std::string::npos) << s.message();
  EXPECT_EQ(FileBytes(path), before);
  EXPECT_EQ(LoadModelFile(path)->info.kind, "dnn");
}

// A filesystem that fills up during the write (tmpfs of 1 MiB, the rest of it taken by a filler
// file): the write fails with ENOSPC, the old model and no temporary file remain.
TEST_F(ExportTest, ExportIntoAFullFilesystemFailsNamingThePathAndKeepsTheOldModel) {
  ScratchMount full(Path("full"), "size=1m");
  if (!full.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << full.error() << ")";
  auto norm = RandomNorm();
  const std::string path = Path("full/model.pt");
  ASSERT_OK(ExportTorchScript(RandomModel(ModelKind::kDnn, 2), norm, InfoFor(2), path));
  const std::string before = FileBytes(path);
  full.Fill();
  HyperParams big;
  big.hidden1 = 256;  // ~0.3 MB of weights: more than the space left
  const Status s = ExportTorchScript(RandomModel(ModelKind::kLstm, 2, big), norm, InfoFor(2), path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("No space left on device"), std::string::npos) << s.message();
  EXPECT_EQ(FileBytes(path), before);
  EXPECT_EQ(LoadModelFile(path)->info.kind, "dnn");
  EXPECT_FALSE(fs::exists(sed::TempPathFor(path)));
}

// The exporting child of KillDuringExportNeverLeavesAHalfWrittenModel: the test binary re-executed
// with only this test, SED_EXPORT_LOOP_PATH set. A fresh process, not a fork: a fork of a process
// that has run LibTorch's thread pools can deadlock in the child (seen: a child waiting on a futex
// forever).
TEST_F(ExportTest, DISABLED_ExportLoopChild) {
  const char* path = std::getenv("SED_EXPORT_LOOP_PATH");
  if (path == nullptr) GTEST_SKIP() << "run by KillDuringExportNeverLeavesAHalfWrittenModel";
  auto norm = RandomNorm();
  HyperParams big;
  big.hidden1 = 256;  // a few hundred KB: the write takes long enough to be hit
  const TrainedModel models[2] = {RandomModel(ModelKind::kDnn, 4, big),
                                  RandomModel(ModelKind::kLstm, 4, big)};
  { std::ofstream(std::string(path) + ".started") << "1\n"; }
  for (int k = 0;; ++k) (void)ExportTorchScript(models[k % 2], norm, InfoFor(4), path);
}

// Starts DISABLED_ExportLoopChild exporting to `path`; its output goes to /dev/null.
pid_t SpawnExporter(const std::string& path) {
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::vector<std::string> argv = {self, "--gtest_filter=ExportTest.DISABLED_ExportLoopChild",
                                   "--gtest_also_run_disabled_tests"};
  std::vector<std::string> env = {"SED_EXPORT_LOOP_PATH=" + path};
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::strncmp(*e, "SED_EXPORT_LOOP_PATH=", 21) != 0) env.push_back(*e);
  }
  std::vector<char*> args, envp;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, args[0], &fa, nullptr, args.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

// SIGKILL at random moments of an export loop (a child process exporting two models in turn over
// one path): the path is never a half-written file. The first child runs until its first export is
// in place (which times one export); the next ones are killed at random moments within two
// exports' time after they start exporting, so that the kill lands in serialising, writing, fsync
// or rename. After each kill the path is a complete model that loads.
TEST_F(ExportTest, KillDuringExportNeverLeavesAHalfWrittenModel) {
  using Clock = std::chrono::steady_clock;
  const std::string path = Path("killed.pt"), started = path + ".started";
  pid_t child = -1;
  struct Reaper {  // a child is never left behind, whichever way the test ends
    pid_t* pid;
    ~Reaper() {
      if (*pid > 0) {
        ::kill(*pid, SIGKILL);
        ::waitpid(*pid, nullptr, 0);
        fs::remove_all(fs::temp_directory_path() / ("sed_models_export_" + std::to_string(*pid)));
      }
    }
  } reaper{&child};
  auto wait_for = [](const std::string& p, int seconds) {
    const auto deadline = Clock::now() + std::chrono::seconds(seconds);
    while (!fs::exists(p) && Clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    return fs::exists(p);
  };
  auto kill_and_check = [&](int round) {
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    fs::remove_all(fs::temp_directory_path() / ("sed_models_export_" + std::to_string(child)));
    child = -1;
    EXPECT_TRUE(WIFSIGNALED(status)) << "round " << round;
    auto loaded = LoadModelFile(path);
    ASSERT_TRUE(loaded.ok()) << "round " << round << ": " << loaded.status().ToString();
    const std::string kind = loaded->info.kind;
    EXPECT_TRUE(kind == "dnn" || kind == "lstm") << kind;
  };
  child = SpawnExporter(path);
  ASSERT_GT(child, 0);
  ASSERT_TRUE(wait_for(started, 60)) << "the exporting child did not start";
  const auto t0 = Clock::now();
  ASSERT_TRUE(wait_for(path, 30)) << "the exporting child wrote nothing in 30 s";
  const auto one_export = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0);
  ASSERT_NO_FATAL_FAILURE(kill_and_check(0));
  std::mt19937 rng(11);
  std::uniform_int_distribution<int64_t> delay_us(0, 2 * one_export.count());
  constexpr int kRounds = 8;
  for (int round = 1; round <= kRounds; ++round) {
    fs::remove(started);
    child = SpawnExporter(path);
    ASSERT_GT(child, 0);
    ASSERT_TRUE(wait_for(started, 60)) << "round " << round << ": the child did not start";
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    ASSERT_NO_FATAL_FAILURE(kill_and_check(round));
  }
  std::printf(
      "[kill during export] one export %.1f ms; %d kills within 2 exports' time, every "
      "one left a complete model\n",
      one_export.count() / 1000.0, kRounds);
}

// Python's torch.jit.load (Debian python3-torch, same version) runs the file and agrees.
TEST_F(ExportTest, PythonTorchJitLoadAgrees) {
  if (std::system("/usr/bin/python3 -c 'import torch, numpy' >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "/usr/bin/python3 with torch and numpy not available";
  }
  for (ModelKind k : {ModelKind::kLogReg, ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    auto m = RandomModel(k, 5);
    auto norm = RandomNorm();
    const std::string model = Path("py.pt"), in = Path("in.f32"), out = Path("out.f32");
    ASSERT_OK(ExportTorchScript(m, norm, InfoFor(5), model));
    auto raw = RawWindows(32, 5, norm).contiguous();
    auto expected = m.PredictProba(Normalise(raw, norm)).contiguous();
    {
      std::ofstream f(in, std::ios::binary);
      f.write(reinterpret_cast<const char*>(raw.data_ptr<float>()), raw.numel() * 4);
    }
    const std::string script =
        "import json, numpy, torch\n"
        "extra = {'metadata.json': ''}\n"
        "m = torch.jit.load('" +
        model +
        "', _extra_files=extra)\n"
        "assert json.loads(extra['metadata.json'])['kind'] == '" +
        ModelKindName(k) +
        "'\n"
        "x = torch.from_numpy(numpy.fromfile('" +
        in +
        "', dtype=numpy.float32).reshape(32, 5, 96))\n"
        "m(x).detach().numpy().astype(numpy.float32).tofile('" +
        out + "')\n";
    { std::ofstream(Path("check.py")) << script; }
    ASSERT_EQ(std::system(("/usr/bin/python3 " + Path("check.py")).c_str()), 0) << ModelKindName(k);
    auto got = torch::empty({32});
    std::ifstream f(out, std::ios::binary);
    f.read(reinterpret_cast<char*>(got.data_ptr<float>()), 32 * 4);
    ASSERT_TRUE(f.good());
    EXPECT_LE((got - expected).abs().max().item<double>(), 1e-5) << ModelKindName(k);
  }
}

}  // namespace
}  // namespace sed::models
