#include "sedmon/fast_scorer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <set>

#include "sedmon/cell_kernel.h"
#include "sedmon/features.h"

namespace sed {

// One session's cache: for each of the last window's blocks (slot = index mod blocks), its index,
// its raw values (to tell a reused block from a different one with the same index) and its layer-1
// input projection; plus the scratch vectors of one forward, so that Score allocates nothing.
class FastState : public ScorerState {
 public:
  FastState(const FastScorer* owner, int blocks, int projection)
      : owner(owner),
        projection_size(projection),
        index(static_cast<size_t>(blocks), std::numeric_limits<int64_t>::min()),
        raw(static_cast<size_t>(blocks) * kNumBlockFeatures),
        proj(static_cast<size_t>(blocks) * projection) {}

  const FastScorer* owner;
  int projection_size;
  std::vector<int64_t> index;
  std::vector<float> raw;
  std::vector<float> proj;
  // scratch
  Eigen::VectorXf x, gates1, h1, c1, gates2, h2, c2;
  Eigen::VectorXf h1_seq;  // layer 1's output, every step of the window
  std::vector<float> scratch;
};

namespace {

std::string Shape(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

// Reads the module's attributes by name, checking each shape, and remembers which it took so that
// a module with parameters this reader does not know is refused (it might use them).
class Reader {
 public:
  Reader(const ModelTensors& m, std::string where) : m_(m), where_(std::move(where)) {}

  StatusOr<const float*> Get(const std::string& name, const std::vector<int64_t>& shape) {
    taken_.insert(name);
    auto it = m_.attributes.find(name);
    if (it == m_.attributes.end()) return Error("has no '" + name + "'");
    const ModelTensor& t = it->second;
    if (!t.is_tensor) return Error("'" + name + "' is not a tensor");
    if (t.dtype != "float32") return Error("'" + name + "' is " + t.dtype + ", expected float32");
    if (t.shape != shape) {
      return Error("'" + name + "' has shape " + Shape(t.shape) + ", expected " + Shape(shape));
    }
    return t.data.data();
  }
  Status Vector(const std::string& name, int64_t n, Eigen::VectorXf* out) {
    SED_ASSIGN_OR_RETURN(const float* t, Get(name, {n}));
    *out = Eigen::Map<const Eigen::VectorXf>(t, n);
    return Status::Ok();
  }
  // A [rows, cols] weight, stored transposed ([cols, rows] row-major) as sedmon/cell_kernel.h
  // takes it.
  Status MatrixT(const std::string& name, int64_t rows, int64_t cols, kernel::Weights* out) {
    SED_ASSIGN_OR_RETURN(const float* t, Get(name, {rows, cols}));
    *out = kernel::Transposed(t, static_cast<int>(rows), static_cast<int>(cols));
    return Status::Ok();
  }
  Status Scalar(const std::string& name, float* out) {
    SED_ASSIGN_OR_RETURN(const float* t, Get(name, {}));
    *out = *t;
    return Status::Ok();
  }
  // Every parameter of the module must have been read.
  Status NoOthers() {
    for (const std::string& p : m_.parameters) {
      if (!taken_.count(p)) return Error("has an unexpected parameter '" + p + "'");
    }
    return Status::Ok();
  }
  Status Error(const std::string& what) const {
    return Status::InvalidArgument(where_ + " " + what);
  }

 private:
  const ModelTensors& m_;
  std::string where_;
  std::set<std::string> taken_;
};

}  // namespace

StatusOr<std::unique_ptr<FastScorer>> FastScorer::Create(const ModelInfo& info,
                                                         const ModelTensors& tensors) {
  std::unique_ptr<FastScorer> s(new FastScorer());
  const std::string& kind = info.kind;
  const std::string& activation = info.architecture.activation;
  const int64_t h1 = info.architecture.hidden1, h2 = info.architecture.hidden2;
  const int64_t blocks = info.window_blocks, features = info.features;
  const int window_blocks = info.spec.blocks();
  const std::string& gate = info.architecture.recurrent_activation;
  const std::string& head = info.architecture.head;
  const bool reset_after = info.architecture.gru_reset_after;
  const std::string where = "fast path: " + kind + " model";
  if (kind == "lr") {
    s->kind_ = Kind::kLogReg;
  } else if (kind == "dnn") {
    s->kind_ = Kind::kDnn;
  } else if (kind == "gru") {
    s->kind_ = Kind::kGru;
  } else if (kind == "lstm") {
    s->kind_ = Kind::kLstm;
  } else {
    return Status::InvalidArgument("fast path: unknown model kind '" + kind +
                                   "' (reads lr, dnn, gru, lstm)");
  }
  if (kind != "lr" && activation != "relu" && activation != "tanh") {
    return Status::InvalidArgument(where + ": unknown activation '" + activation +
                                   "' (reads relu, tanh)");
  }
  if (features != kNumBlockFeatures) {
    return Status::InvalidArgument(where + ": " + std::to_string(features) +
                                   " features per block, expected " +
                                   std::to_string(kNumBlockFeatures));
  }
  if (blocks != window_blocks || blocks < 1) {
    return Status::InvalidArgument(where + ": window_blocks " + std::to_string(blocks) +
                                   " in metadata.json, the serving window has " +
                                   std::to_string(window_blocks));
  }
  if (kind != "lr" && (h1 < 1 || h2 < 1)) {
    return Status::InvalidArgument(where + ": hidden sizes " + std::to_string(h1) + ", " +
                                   std::to_string(h2) + " must be >= 1");
  }
  if (kind != "lr" && gate != "sigmoid" && gate != "hard_sigmoid") {
    return Status::InvalidArgument(where + ": unknown recurrent_activation '" + gate +
                                   "' (reads sigmoid, hard_sigmoid)");
  }
  if (kind != "lr" && head != "relu2" && head != "dense") {
    return Status::InvalidArgument(where + ": unknown head '" + head + "' (reads relu2, dense)");
  }
  s->relu_ = activation == "relu";
  s->hard_sigmoid_ = gate == "hard_sigmoid";
  s->reset_after_ = reset_after;
  s->blocks_ = static_cast<int>(blocks);
  const int64_t F = kNumBlockFeatures, D = blocks * F;
  Reader r(tensors, where);
  // Buffers first: every kind has them.
  SED_RETURN_IF_ERROR(r.Vector("norm_mean", F, &s->norm_mean_));
  SED_RETURN_IF_ERROR(r.Vector("norm_std", F, &s->norm_std_));
  {
    // The module's statistics through the one normaliser
    // (infer/features/include/sedmon/normalizer.h).
    auto normalizer = Normalizer::FromStatistics(
        std::vector<double>(s->norm_mean_.data(), s->norm_mean_.data() + F),
        std::vector<double>(s->norm_std_.data(), s->norm_std_.data() + F));
    if (!normalizer.ok()) return normalizer.status().WithContext(where);
    s->normalizer_ = std::move(*normalizer);
  }
  SED_RETURN_IF_ERROR(r.Scalar("calib_a", &s->calib_a_));
  SED_RETURN_IF_ERROR(r.Scalar("calib_b", &s->calib_b_));
  // The exporter adds the output layer exactly when the head is dense or hidden2 != 2
  // (models::HasOutputLayer); its forward then uses it.
  s->has_out_ = kind != "lr" && (head == "dense" || h2 != 2);
  switch (s->kind_) {
    case Kind::kLogReg: {
      SED_RETURN_IF_ERROR(r.Vector("lr_w", D, &s->lr_w_));
      Eigen::VectorXf b;
      SED_RETURN_IF_ERROR(r.Vector("lr_b", 1, &b));
      s->lr_b_ = b(0);
      break;
    }
    case Kind::kDnn:
      SED_RETURN_IF_ERROR(r.MatrixT("l1_w", h1, D, &s->l1_w_));
      SED_RETURN_IF_ERROR(r.Vector("l1_b", h1, &s->l1_b_));
      SED_RETURN_IF_ERROR(r.MatrixT("l2_w", h2, h1, &s->l2_w_));
      SED_RETURN_IF_ERROR(r.Vector("l2_b", h2, &s->l2_b_));
      break;
    case Kind::kGru:
    case Kind::kLstm: {
      const bool lstm = s->kind_ == Kind::kLstm;
      const int64_t g = lstm ? 4 : 3;
      for (int layer = 1; layer <= 2; ++layer) {
        const int64_t in = layer == 1 ? F : h1, h = layer == 1 ? h1 : h2;
        const std::string p = "l" + std::to_string(layer) + "_";
        Recurrent& l = layer == 1 ? s->r1_ : s->r2_;
        l.hidden = static_cast<int>(h);
        l.cell = {lstm, s->relu_, s->hard_sigmoid_, reset_after, l.hidden};
        Eigen::VectorXf b_ih;
        SED_RETURN_IF_ERROR(r.MatrixT(p + "w_ih", g * h, in, &l.w_ih));
        SED_RETURN_IF_ERROR(r.MatrixT(p + "w_hh", g * h, h, &l.w_hh));
        SED_RETURN_IF_ERROR(r.Vector(p + "b_ih", g * h, &b_ih));
        SED_RETURN_IF_ERROR(r.Vector(p + "b_hh", g * h, &l.b_hh));
        // LSTM: the exported forward adds both biases to the input projection (b_ih + b_hh, in
        // float32, before the matmul adds them to W_ih x) and so do we.
        l.b_in = lstm ? Eigen::VectorXf(b_ih + l.b_hh) : b_ih;
      }
      break;
    }
  }
  if (s->has_out_) {
    SED_RETURN_IF_ERROR(r.MatrixT("out_w", 2, h2, &s->out_w_));
    SED_RETURN_IF_ERROR(r.Vector("out_b", 2, &s->out_b_));
  } else if (kind != "lr" && h2 != 2) {
    return r.Error("has hidden2 " + std::to_string(h2) + " and no output layer");
  }
  SED_RETURN_IF_ERROR(r.NoOthers());
  return StatusOr<std::unique_ptr<FastScorer>>(std::move(s));
}

std::unique_ptr<ScorerState> FastScorer::NewState() const {
  if (kind_ != Kind::kGru && kind_ != Kind::kLstm) return nullptr;
  return std::make_unique<FastState>(this, blocks_, static_cast<int>(r1_.w_ih.cols()));
}

void FastScorer::Normalise(const float* raw, float* out) const {
  // As the module: NaN -> norm_mean, then (x - mean) / std (the imputed value becomes 0 exactly).
  std::copy(raw, raw + kNumBlockFeatures, out);
  normalizer_.Apply(out, kNumBlockFeatures);
}

float FastScorer::Calibrated(float z0, float z1) const {
  const float u = calib_a_ * (z1 - z0) + calib_b_;
  return 1.0f / (1.0f + std::exp(-u));
}

StatusOr<float> FastScorer::Score(const float* window, int64_t first_block, ScorerState* state) {
  if (kind_ == Kind::kLogReg || kind_ == Kind::kDnn) {
    if (state != nullptr) {
      return Status::FailedPrecondition("fast path: a state passed to a stateless scorer");
    }
    return ScoreFlat(window);
  }
  FastState* fs = nullptr;
  std::unique_ptr<FastState> local;
  if (state == nullptr) {
    local = std::make_unique<FastState>(this, blocks_, static_cast<int>(r1_.w_ih.cols()));
    fs = local.get();
  } else {
    fs = dynamic_cast<FastState*>(state);
    if (fs == nullptr || fs->owner != this) {
      return Status::FailedPrecondition("fast path: a state made by another scorer");
    }
  }
  return ScoreRecurrent(window, first_block, fs);
}

StatusOr<float> FastScorer::ScoreFlat(const float* window) const {
  const int64_t D = static_cast<int64_t>(blocks_) * kNumBlockFeatures;
  Eigen::VectorXf x(D);
  for (int t = 0; t < blocks_; ++t) {
    Normalise(window + t * kNumBlockFeatures, x.data() + t * kNumBlockFeatures);
  }
  if (kind_ == Kind::kLogReg) {
    const float z = lr_w_.dot(x) + lr_b_;
    return Calibrated(0.0f, z);
  }
  Eigen::VectorXf h1(l1_w_.cols()), h2(l2_w_.cols());
  kernel::Affine(l1_w_.data(), l1_b_.data(), h1.size(), D, x.data(), h1.data());
  kernel::Activate(relu_, h1.data(), h1.size());
  kernel::Affine(l2_w_.data(), l2_b_.data(), h2.size(), h1.size(), h1.data(), h2.data());
  kernel::Activate(relu_, h2.data(), h2.size());
  if (has_out_) {
    float z[2];
    kernel::Affine(out_w_.data(), out_b_.data(), 2, h2.size(), h2.data(), z);
    return Calibrated(z[0], z[1]);
  }
  return Calibrated(h2(0), h2(1));
}

const float* FastScorer::Projection(const float* raw_block, int64_t index, FastState* s) const {
  const int64_t n = blocks_;
  const size_t slot = static_cast<size_t>(((index % n) + n) % n);
  const size_t bytes = sizeof(float) * kNumBlockFeatures;
  float* raw = s->raw.data() + slot * kNumBlockFeatures;
  float* proj = s->proj.data() + slot * static_cast<size_t>(s->projection_size);
  // Bitwise comparison: NaN marks compare equal to themselves, a changed value never does.
  if (s->index[slot] == index && std::memcmp(raw, raw_block, bytes) == 0) return proj;
  s->index[slot] = std::numeric_limits<int64_t>::min();
  std::memcpy(raw, raw_block, bytes);
  s->x.resize(kNumBlockFeatures);
  Normalise(raw_block, s->x.data());
  kernel::Affine(r1_.w_ih.data(), r1_.b_in.data(), s->projection_size, kNumBlockFeatures,
                 s->x.data(), proj);
  s->index[slot] = index;
  return proj;
}

float FastScorer::ScoreRecurrent(const float* window, int64_t first_block, FastState* s) const {
  const int G1 = r1_.cell.gates() * r1_.hidden, G2 = r2_.cell.gates() * r2_.hidden;
  s->gates1.resize(G1);  // no-ops after the first window
  const int H1 = r1_.hidden;
  s->gates2.resize(static_cast<Eigen::Index>(blocks_) * G2);
  s->h1.resize(H1);
  s->c1.resize(H1);
  s->h1_seq.resize(static_cast<Eigen::Index>(blocks_) * H1);
  s->h2.resize(r2_.hidden);
  s->c2.resize(r2_.hidden);
  s->scratch.resize(std::max(kernel::StepScratch(r1_.cell, 1), kernel::StepScratch(r2_.cell, 1)));
  float *h1 = s->h1.data(), *c1 = s->c1.data(), *h2 = s->h2.data(), *c2 = s->c2.data();
  float* h1_seq = s->h1_seq.data();
  // Layer 1 over the window first (the state in place, sedmon/cell_kernel.h allows it), then layer
  // 2's input for every step in one AffineRows, then layer 2: the same sums as step by step, but a
  // small layer 2's products (a chain of dependent multiply-adds each) run side by side.
  for (int t = 0; t < blocks_; ++t) {
    const float* gx1 = Projection(window + t * kNumBlockFeatures, first_block + t, s);
    std::copy(gx1, gx1 + G1, s->gates1.data());
    kernel::Step(r1_.cell, r1_.w_hh.data(), r1_.b_hh.data(), 1, t == 0, s->gates1.data(), G1, h1,
                 c1, h1, c1, s->scratch.data());
    std::copy(h1, h1 + H1, h1_seq + static_cast<ptrdiff_t>(t) * H1);
  }
  kernel::AffineRows(r2_.w_ih.data(), r2_.b_in.data(), G2, H1, blocks_, h1_seq, H1,
                     s->gates2.data(), G2);
  for (int t = 0; t < blocks_; ++t) {
    kernel::Step(r2_.cell, r2_.w_hh.data(), r2_.b_hh.data(), 1, t == 0,
                 s->gates2.data() + static_cast<ptrdiff_t>(t) * G2, G2, h2, c2, h2, c2,
                 s->scratch.data());
  }
  if (has_out_) {
    float z[2];
    kernel::Affine(out_w_.data(), out_b_.data(), 2, r2_.hidden, h2, z);
    return Calibrated(z[0], z[1]);
  }
  return Calibrated(h2[0], h2[1]);
}

StatusOr<double> MaxDifference(FastScorer& fast, Scorer& reference, int windows) {
  const int T = fast.window_blocks(), F = kNumBlockFeatures;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::mt19937 rng(20240613);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  auto random_block = [&](float* out) {
    for (int f = 0; f < F; ++f) {
      out[f] = uniform(rng) < 0.2f ? nan : fast.norm_mean()[f] + fast.norm_std()[f] * normal(rng);
    }
  };
  double worst = 0.0;
  auto compare = [&](const float* w, int64_t first, ScorerState* state) -> Status {
    SED_ASSIGN_OR_RETURN(float a, fast.Score(w, first, state));
    SED_ASSIGN_OR_RETURN(float b, reference.Score(w));
    if (std::isnan(a) != std::isnan(b)) {
      return Status::Internal("fast path: p = " + std::to_string(a) +
                              ", reference p = " + std::to_string(b));
    }
    if (!std::isnan(a)) worst = std::max(worst, std::fabs(static_cast<double>(a) - b));
    return Status::Ok();
  };
  std::vector<float> w(static_cast<size_t>(T) * F);
  for (int k = 0; k < windows; ++k) {
    for (int t = 0; t < T; ++t) random_block(w.data() + t * F);
    if (k == 0) std::fill(w.begin(), w.end(), nan);
    if (k == 1) {
      std::fill(w.begin(), w.begin() + F, nan);
      if (T > 2) std::fill(w.begin() + 2 * F, w.begin() + 3 * F, nan);
    }
    SED_RETURN_IF_ERROR(compare(w.data(), 0, nullptr));
  }
  // Sliding: one stream of blocks, one state, the index jumping (a reconnect) halfway.
  std::unique_ptr<ScorerState> state = fast.NewState();
  std::vector<float> stream(static_cast<size_t>(windows + T - 1) * F);
  for (int b = 0; b < windows + T - 1; ++b) random_block(stream.data() + b * F);
  std::fill(stream.begin() + F, stream.begin() + 2 * F, nan);
  for (int k = 0; k < windows; ++k) {
    const int64_t first = k < windows / 2 ? 100 + k : 5000 + k;
    SED_RETURN_IF_ERROR(compare(stream.data() + static_cast<size_t>(k) * F, first, state.get()));
  }
  return worst;
}

}  // namespace sed
