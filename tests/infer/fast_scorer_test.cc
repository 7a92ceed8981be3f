#include "sedmon/fast_scorer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <thread>

#include "sedmon/dataset.h"
#include "sedmon/features.h"
#include "sedmon/model.h"
#include "sedmon/model_file.h"
#include "sedmon/model_loader.h"
#include "sedmon/scorer.h"
#include "sedmon/torchscript_export.h"
#include "sedmon/torchscript_scorer.h"

namespace sed {
namespace {

namespace fs = std::filesystem;
using models::ModelKind;

constexpr double kTolerance = 1e-5;  // the daemon's load-time check (kFastCheckTolerance)
const float kNaN = std::numeric_limits<float>::quiet_NaN();

struct Case {
  ModelKind kind;
  const char* activation;
  double tau;
  int hidden2 = 2;
  // The paper's open choices (models/include/sedmon/hyper_params.h).
  bool hard_sigmoid = false, reset_after = true, dense_head = false;
  std::string Name() const {
    return std::string(models::ModelKindName(kind)) + "-" + activation + "-tau" +
           std::to_string(static_cast<int>(tau)) + "-h" + std::to_string(hidden2) +
           (hard_sigmoid ? "-hard" : "") + (reset_after ? "" : "-resetbefore") +
           (dense_head ? "-dense" : "");
  }
};

class FastScorerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        new fs::path(fs::temp_directory_path() / ("sed_fast_scorer_" + std::to_string(::getpid())));
    fs::create_directories(*dir_);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  // A tiny model of the case trained for one epoch on random windows (a trained model, with
  // biases and calibration away from their initial values), exported as `train_sed fit` does.
  static std::string TrainAndExport(const Case& c) {
    torch::manual_seed(3);
    const int blocks = static_cast<int>(c.tau / kBlockSeconds) + 1;
    models::HyperParams hp;
    hp.hidden1 = 16;
    hp.hidden2 = c.hidden2;
    hp.activation = c.activation;
    hp.recurrent_activation = c.hard_sigmoid ? "hard_sigmoid" : "sigmoid";
    hp.gru_reset_after = c.reset_after;
    hp.head = c.dense_head ? "dense" : "relu2";
    hp.max_epochs = 1;
    hp.batch_size = 16;
    hp.threads = 1;
    hp.lbfgs_max_iter = 10;
    auto data = [&](int64_t n) {
      models::Dataset d{torch::randn({n, blocks, kNumBlockFeatures}),
                        (torch::arange(n) % 3 == 0).to(torch::kInt64)};
      return d;
    };
    auto trained = models::Train(c.kind, hp, data(48), data(16));
    EXPECT_TRUE(trained.ok()) << trained.status().ToString();
    if (!trained.ok()) return "";
    trained->set_platt(1.3, -0.4);
    // Raw features far from z-scores, so that a wrong normalisation cannot go unnoticed.
    models::Normalizer norm{torch::randn({kNumBlockFeatures}) * 3,
                            torch::rand({kNumBlockFeatures}) + 0.5};
    ModelInfo info;
    info.spec = WindowSpec{c.tau, 0.0};
    const std::string path = (*dir_ / (c.Name() + ".pt")).string();
    const Status s = models::ExportTorchScript(*trained, norm, info, path);
    EXPECT_TRUE(s.ok()) << s.ToString();
    return path;
  }

  static fs::path* dir_;
};
fs::path* FastScorerTest::dir_ = nullptr;

// A raw block around the model's normalisation with ~15% NaN; all NaN when `missing`.
void RandomBlock(const FastScorer& f, std::mt19937* rng, bool missing, float* out) {
  std::normal_distribution<float> normal(0.0f, 1.5f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < kNumBlockFeatures; ++i) {
    out[i] = missing || u(*rng) < 0.15f ? kNaN : f.norm_mean()[i] + f.norm_std()[i] * normal(*rng);
  }
}

std::vector<Case> AllCases() {
  std::vector<Case> cases;
  for (double tau : {0.0, 1.0, 5.0}) {
    cases.push_back({ModelKind::kLogReg, "relu", tau});
    cases.push_back({ModelKind::kDnn, "relu", tau});
    for (ModelKind k : {ModelKind::kGru, ModelKind::kLstm}) {
      for (const char* act : {"relu", "tanh"}) cases.push_back({k, act, tau});
    }
  }
  // The optional output layer (hidden2 != 2) of every network kind.
  cases.push_back({ModelKind::kDnn, "tanh", 1.0, 3});
  cases.push_back({ModelKind::kGru, "relu", 1.0, 3});
  cases.push_back({ModelKind::kLstm, "tanh", 1.0, 3});
  // Keras 2.2's readings: hard_sigmoid gates, GRU reset before W_hh, a Dense(2) head.
  cases.push_back({ModelKind::kLstm, "relu", 5.0, 2, /*hard_sigmoid=*/true});
  cases.push_back({ModelKind::kGru, "relu", 5.0, 2, true, /*reset_after=*/false});
  cases.push_back({ModelKind::kGru, "tanh", 1.0, 2, false, false});
  cases.push_back({ModelKind::kDnn, "relu", 1.0, 2, false, true, /*dense_head=*/true});
  cases.push_back({ModelKind::kLstm, "relu", 1.0, 2, true, true, true});
  return cases;
}

TEST_F(FastScorerTest, EqualsTorchScriptForEveryKindStatelessAndSliding) {
  double worst = 0.0;
  for (const Case& c : AllCases()) {
    SCOPED_TRACE(c.Name());
    const std::string path = TrainAndExport(c);
    auto serving = LoadModelFile(path);
    ASSERT_TRUE(serving.ok()) << serving.status().ToString();
    auto fast = CreateFastScorer(*serving);
    ASSERT_TRUE(fast.ok()) << fast.status().ToString();
    TorchScriptScorer reference(*serving);
    FastScorer& f = **fast;
    const int T = serving->info.spec.blocks(), F = kNumBlockFeatures;
    ASSERT_EQ(f.window_blocks(), T);
    const bool recurrent = c.kind == ModelKind::kGru || c.kind == ModelKind::kLstm;
    EXPECT_EQ(f.NewState() != nullptr, recurrent);
    std::mt19937 rng(11);
    auto expect_equal = [&](const float* w, int64_t first, ScorerState* state, const char* what) {
      auto a = f.Score(w, first, state);
      auto b = reference.Score(w);
      ASSERT_TRUE(a.ok()) << a.status().ToString();
      ASSERT_TRUE(b.ok()) << b.status().ToString();
      EXPECT_NEAR(*a, *b, kTolerance) << what << " first_block " << first;
      worst = std::max(worst, std::fabs(static_cast<double>(*a) - *b));
    };
    // Stateless: random windows, one all missing, one with whole blocks missing.
    std::vector<float> w(static_cast<size_t>(T) * F);
    float lo = 1, hi = 0;
    for (int k = 0; k < 12; ++k) {
      for (int t = 0; t < T; ++t) RandomBlock(f, &rng, k == 0 || (k == 1 && t % 2 == 0), &w[t * F]);
      expect_equal(w.data(), 0, nullptr, "stateless");
      lo = std::min(lo, *f.Score(w.data()));
      hi = std::max(hi, *f.Score(w.data()));
    }
    // The windows must move p, or equality would say little.
    EXPECT_GT(hi - lo, 1e-3) << "p in [" << lo << ", " << hi << "]";
    // Sliding through one state: 20 consecutive windows; then the session restarts after a gap
    // (first_block jumps, new data); then a caller that repeats first_block with other data (the
    // cache must notice the changed values); then back to index 0 with the first stream's data.
    std::unique_ptr<ScorerState> state = f.NewState();
    std::vector<float> stream(static_cast<size_t>(20 + T) * F);
    for (int b = 0; b < 20 + T; ++b) RandomBlock(f, &rng, b == 3, &stream[b * F]);
    for (int k = 0; k < 20; ++k) expect_equal(&stream[k * F], k, state.get(), "sliding");
    std::vector<float> after_gap(static_cast<size_t>(8 + T) * F);
    for (int b = 0; b < 8 + T; ++b) RandomBlock(f, &rng, false, &after_gap[b * F]);
    for (int k = 0; k < 8; ++k) expect_equal(&after_gap[k * F], 1000 + k, state.get(), "after gap");
    for (int k = 0; k < 3; ++k) expect_equal(&stream[k * F], 1007, state.get(), "same index");
    expect_equal(&stream[0], 0, state.get(), "back to the start");
    // The load-time check agrees.
    auto dp = MaxDifference(f, reference);
    ASSERT_TRUE(dp.ok()) << dp.status().ToString();
    EXPECT_LE(*dp, kTolerance);
  }
  std::printf("max |p_fast - p_torchscript| over every case: %.3g\n", worst);
}

// Sessions on several threads share one FastScorer without a lock; each has its own state, and
// gets exactly what it gets alone.
TEST_F(FastScorerTest, SessionsOnSeveralThreadsGetWhatTheyGetAlone) {
  const std::string path = TrainAndExport({ModelKind::kLstm, "tanh", 5.0});
  auto serving = LoadModelFile(path);
  ASSERT_TRUE(serving.ok()) << serving.status().ToString();
  auto fast = CreateFastScorer(*serving);
  ASSERT_TRUE(fast.ok()) << fast.status().ToString();
  FastScorer& f = **fast;
  const int T = f.window_blocks(), F = kNumBlockFeatures, kWindows = 200, kThreads = 4;
  std::vector<std::vector<float>> streams(kThreads);
  std::vector<std::vector<float>> alone(kThreads), together(kThreads);
  std::mt19937 rng(5);
  for (int i = 0; i < kThreads; ++i) {
    streams[i].resize(static_cast<size_t>(kWindows + T) * F);
    for (int b = 0; b < kWindows + T; ++b) RandomBlock(f, &rng, false, &streams[i][b * F]);
    for (int k = 0; k < kWindows; ++k) alone[i].push_back(*f.Score(&streams[i][k * F]));
  }
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      auto state = f.NewState();
      for (int k = 0; k < kWindows; ++k) {
        together[i].push_back(*f.Score(&streams[i][k * F], k, state.get()));
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(alone, together);
}

TEST_F(FastScorerTest, MalformedModuleIsRejectedWithTheReason) {
  const Case c{ModelKind::kLstm, "relu", 1.0};
  const std::string path = TrainAndExport(c);
  auto serving = LoadModelFile(path);
  ASSERT_TRUE(serving.ok()) << serving.status().ToString();
  ASSERT_TRUE(CreateFastScorer(*serving).ok());
  auto expect_error = [&](const ModelFile& m, const std::string& words) {
    auto f = CreateFastScorer(m);
    ASSERT_FALSE(f.ok()) << words;
    EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(f.status().message().find(words), std::string::npos) << f.status().message();
  };
  // A fresh load each time: every load has its own class type, so adding attributes to one module
  // cannot change another.
  auto copy = [&] {
    auto m = LoadModelFile(path);
    EXPECT_TRUE(m.ok()) << m.status().ToString();
    return std::move(m).value();
  };
  // A ModelInfo that is not the module's (FromJson refuses such a file; the fast path does not
  // trust it either).
  {
    ModelFile m = copy();
    m.info.kind = "svm";
    expect_error(m, "unknown model kind 'svm'");
  }
  {
    ModelFile m = copy();
    m.info.architecture.activation = "gelu";
    expect_error(m, "unknown activation 'gelu'");
  }
  {
    ModelFile m = copy();
    m.info.architecture.hidden1 = 17;
    expect_error(m, "'l1_w_ih' has shape [64, 96], expected [68, 96]");
  }
  {
    ModelFile m = copy();
    m.info.kind = "gru";  // an LSTM's 4H rows read as a GRU's 3H
    expect_error(m, "'l1_w_ih' has shape [64, 96], expected [48, 96]");
  }
  {
    ModelFile m = copy();
    m.info.architecture.hidden2 = 0;
    expect_error(m, "hidden sizes 16, 0 must be >= 1");
  }
  {
    ModelFile m = copy();
    m.info.window_blocks += 1;
    expect_error(m, "window_blocks 4 in metadata.json, the serving window has 3");
  }
  {
    ModelFile m = copy();
    m.module.setattr("norm_std", torch::ones({kNumBlockFeatures}, torch::kFloat64));
    expect_error(m, "'norm_std' is Double, expected float32");
  }
  {
    ModelFile m = copy();
    m.module.register_parameter("l3_w_ih", torch::zeros({4, 4}), /*is_buffer=*/false);
    expect_error(m, "unexpected parameter 'l3_w_ih'");
  }
  {
    // A file TorchScript serves but the fast path cannot read: auto falls back, fast refuses.
    ModelFile m = copy();
    m.module.register_parameter("extra", torch::zeros({2}), /*is_buffer=*/false);
    const std::string odd = (*dir_ / "odd.pt").string();
    m.module.save(odd, {{kMetadataFile, m.info.ToJson().dump()}});
    auto served = LoadServedModel(odd, ScorerChoice::kAuto);
    ASSERT_TRUE(served.ok()) << served.status().ToString();
    EXPECT_EQ((*served)->scorer_name, "torchscript");
    auto forced = LoadServedModel(odd, ScorerChoice::kFast);
    ASSERT_FALSE(forced.ok());
    EXPECT_NE(forced.status().message().find("unexpected parameter 'extra'"), std::string::npos)
        << forced.status().message();
  }
}

TEST_F(FastScorerTest, LoadServedModelPicksTheScorer) {
  const std::string path = TrainAndExport({ModelKind::kGru, "tanh", 5.0});
  for (auto [choice, name] :
       {std::pair{ScorerChoice::kAuto, "fast"}, std::pair{ScorerChoice::kFast, "fast"},
        std::pair{ScorerChoice::kTorchScript, "torchscript"}}) {
    auto served = LoadServedModel(path, choice);
    ASSERT_TRUE(served.ok()) << served.status().ToString();
    EXPECT_EQ((*served)->scorer_name, name);
    EXPECT_STREQ((*served)->scorer->name(), name);
  }
  EXPECT_TRUE(ParseScorerChoice("auto").ok());
  EXPECT_FALSE(ParseScorerChoice("eigen").ok());
}

}  // namespace
}  // namespace sed
