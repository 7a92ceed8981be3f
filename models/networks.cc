#include "networks.h"

#include <cmath>

#include "fused_rnn.h"

namespace sed::models {
namespace {

torch::Tensor Act(const torch::Tensor& x, bool relu) {
  return relu ? torch::relu(x) : torch::tanh(x);
}

// Keras glorot_uniform for a weight stored as [out, in].
torch::Tensor Glorot(int64_t out, int64_t in) {
  const double limit = std::sqrt(6.0 / static_cast<double>(in + out));
  return torch::empty({out, in}).uniform_(-limit, limit);
}

class LogRegNet : public SedNet {
 public:
  explicit LogRegNet(int64_t dim) {
    w_ = register_parameter("lr_w", torch::zeros({dim}));
    b_ = register_parameter("lr_b", torch::zeros({1}));
  }
  torch::Tensor forward(const torch::Tensor& x) override {
    auto z = torch::addmv(b_, x.reshape({x.size(0), -1}), w_);  // [N]
    return torch::stack({torch::zeros_like(z), z}, 1);
  }

 private:
  torch::Tensor w_, b_;
};

// Dropout of the given placement (HyperParams::dropout_at) at one of the three points where a
// placement may put it; a no-op outside training.
enum class DropPoint { kInputs, kBetween, kAfterLast };
bool DropsAt(const HyperParams& hp, DropPoint point) {
  if (hp.dropout_at == "between") return point == DropPoint::kBetween;
  if (hp.dropout_at == "after_each") return point != DropPoint::kInputs;
  return point != DropPoint::kAfterLast;  // "inputs": the inputs of layers 1 and 2
}

// Keras's recurrent `dropout=` draws one mask per sequence and feature, shared by every step.
torch::Tensor SequenceDropout(const torch::Tensor& x, double p, bool train) {
  if (!train || p == 0.0) return x;
  auto mask = torch::dropout(torch::ones({x.size(0), 1, x.size(2)}, x.options()), p, true);
  return x * mask;
}

// The output layer (out_w [2, H2], out_b, no activation): there when the head is "dense" or when
// layer 2 does not have the 2 units a softmax needs.
struct OutputLayer {
  torch::Tensor w, b;
  void Register(torch::nn::Module* m, const HyperParams& hp) {
    if (!HasOutputLayer(hp)) return;
    w = m->register_parameter("out_w", Glorot(2, hp.hidden2));
    b = m->register_parameter("out_b", torch::zeros({2}));
  }
  torch::Tensor Apply(const torch::Tensor& h) const {
    return w.defined() ? torch::addmm(b, h, w.t()) : h;
  }
};

class DnnNet : public SedNet {
 public:
  DnnNet(const HyperParams& hp, int64_t dim)
      : relu_(hp.activation == "relu"),
        p_(hp.dropout),
        drop_in_(DropsAt(hp, DropPoint::kInputs)),
        drop_mid_(DropsAt(hp, DropPoint::kBetween)),
        drop_last_(DropsAt(hp, DropPoint::kAfterLast)) {
    l1_w_ = register_parameter("l1_w", Glorot(hp.hidden1, dim));
    l1_b_ = register_parameter("l1_b", torch::zeros({hp.hidden1}));
    l2_w_ = register_parameter("l2_w", Glorot(hp.hidden2, hp.hidden1));
    l2_b_ = register_parameter("l2_b", torch::zeros({hp.hidden2}));
    out_.Register(this, hp);
  }
  torch::Tensor forward(const torch::Tensor& x) override { return out_.Apply(last_hidden(x)); }
  torch::Tensor last_hidden(const torch::Tensor& x) override {
    auto in = x.reshape({x.size(0), -1});
    if (drop_in_) in = torch::dropout(in, p_, is_training());
    auto h = Act(torch::addmm(l1_b_, in, l1_w_.t()), relu_);
    if (drop_mid_) h = torch::dropout(h, p_, is_training());
    h = Act(torch::addmm(l2_b_, h, l2_w_.t()), relu_);
    if (drop_last_) h = torch::dropout(h, p_, is_training());
    return h;
  }

 private:
  bool relu_;
  double p_;
  bool drop_in_, drop_mid_, drop_last_;
  torch::Tensor l1_w_, l1_b_, l2_w_, l2_b_;
  OutputLayer out_;
};

class RecurrentNet : public SedNet {
 public:
  RecurrentNet(bool lstm, const HyperParams& hp, int64_t features)
      : p_(hp.dropout),
        drop_in_(DropsAt(hp, DropPoint::kInputs)),
        drop_mid_(DropsAt(hp, DropPoint::kBetween)),
        drop_last_(DropsAt(hp, DropPoint::kAfterLast)) {
    const CellOptions cell = CellOptionsOf(lstm, hp);
    l1_ = register_module("l1", std::make_shared<RecurrentLayer>(cell, features, hp.hidden1));
    l2_ = register_module("l2", std::make_shared<RecurrentLayer>(cell, hp.hidden1, hp.hidden2));
    out_.Register(this, hp);
  }
  torch::Tensor forward(const torch::Tensor& x) override { return out_.Apply(last_hidden(x)); }
  torch::Tensor last_hidden(const torch::Tensor& x) override {
    const bool train = is_training();
    // "inputs" is Keras's `dropout=`: one mask per sequence; the others drop per step.
    auto in = drop_in_ ? SequenceDropout(x, p_, train) : x;
    auto seq = l1_->forward(in, /*sequence=*/true);
    if (drop_mid_) seq = torch::dropout(seq, p_, train);
    if (drop_in_) seq = SequenceDropout(seq, p_, train);
    auto h = l2_->forward(seq, /*sequence=*/false);
    if (drop_last_) h = torch::dropout(h, p_, train);
    return h;
  }

 private:
  double p_;
  bool drop_in_, drop_mid_, drop_last_;
  std::shared_ptr<RecurrentLayer> l1_, l2_;
  OutputLayer out_;
};

}  // namespace

CellOptions CellOptionsOf(bool lstm, const HyperParams& hp) {
  CellOptions c;
  c.lstm = lstm;
  c.relu = hp.activation == "relu";
  c.hard_sigmoid = hp.recurrent_activation == "hard_sigmoid";
  c.reset_after = hp.gru_reset_after;
  c.single_bias = hp.rnn_bias == "single";
  c.fused = hp.rnn_impl == "fused";
  return c;
}

torch::Tensor Gate(const torch::Tensor& x, bool hard_sigmoid) {
  return hard_sigmoid ? torch::clamp(x * 0.2 + 0.5, 0.0, 1.0) : torch::sigmoid(x);
}

RecurrentLayer::RecurrentLayer(const CellOptions& cell, int64_t input_size, int64_t hidden)
    : cell_(cell), hidden_(hidden) {
  const bool lstm = cell.lstm;
  const int64_t g = lstm ? 4 : 3;
  w_ih = register_parameter("w_ih", Glorot(g * hidden, input_size));
  auto rec = torch::empty({g * hidden, hidden});
  torch::nn::init::orthogonal_(rec);
  w_hh = register_parameter("w_hh", rec);
  auto b = torch::zeros({g * hidden});
  if (lstm) b.narrow(0, hidden, hidden).fill_(1.0);  // Keras unit_forget_bias
  b_ih = register_parameter("b_ih", b);
  // With one bias, b_hh stays a zero parameter (the export and the scorers read the same two
  // vectors) that no optimiser moves: its gradient is never computed.
  b_hh =
      register_parameter("b_hh", torch::zeros({g * hidden}), /*requires_grad=*/!cell.single_bias);
}

torch::Tensor RecurrentLayer::forward(const torch::Tensor& x, bool sequence) {
  // The fused node equals this function to float rounding (tests/models/fused_rnn_test.cc); using
  // it in evaluation too keeps validation as fast as training.
  if (cell_.fused && FusedRecurrentSupports(x, w_ih)) {
    return FusedRecurrentForward(cell_, x, w_ih, w_hh, b_ih, b_hh, sequence);
  }
  const int64_t n = x.size(0), steps = x.size(1), in = x.size(2), h_size = hidden_;
  const bool lstm = cell_.lstm, relu = cell_.relu, hard = cell_.hard_sigmoid;
  const int64_t g = lstm ? 4 : 3;
  // LSTM: both biases fold into the input projection; GRU keeps b_hh inside r * (.).
  auto bias = lstm ? b_ih + b_hh : b_ih;
  auto xp = torch::addmm(bias, x.reshape({n * steps, in}), w_ih.t()).view({n, steps, g * h_size});
  auto whh_t = w_hh.t();
  // GRU with the reset gate before W_hh (Keras reset_after=False): the r, z rows and the n rows of
  // W_hh are applied separately, the n rows to r * h.
  auto whh_rz_t = w_hh.narrow(0, 0, 2 * h_size).t(),
       whh_n_t = w_hh.narrow(0, 2 * h_size, h_size).t();
  auto bhh_rz = b_hh.narrow(0, 0, 2 * h_size), bhh_n = b_hh.narrow(0, 2 * h_size, h_size);
  std::vector<torch::Tensor> outputs;
  if (sequence) outputs.reserve(steps);
  torch::Tensor h, c;
  for (int64_t t = 0; t < steps; ++t) {
    auto gx = xp.select(1, t);
    if (lstm) {
      auto gates = t == 0 ? gx : torch::addmm(gx, h, whh_t);
      auto ifo_i = Gate(gates.narrow(1, 0, 2 * h_size), hard);
      auto i = ifo_i.narrow(1, 0, h_size), f = ifo_i.narrow(1, h_size, h_size);
      auto cand = Act(gates.narrow(1, 2 * h_size, h_size), relu);
      auto o = Gate(gates.narrow(1, 3 * h_size, h_size), hard);
      c = t == 0 ? i * cand : f * c + i * cand;
      h = o * Act(c, relu);
    } else if (cell_.reset_after) {
      auto gh = t == 0 ? b_hh.expand({n, g * h_size}) : torch::addmm(b_hh, h, whh_t);
      auto rz = Gate(gx.narrow(1, 0, 2 * h_size) + gh.narrow(1, 0, 2 * h_size), hard);
      auto r = rz.narrow(1, 0, h_size), z = rz.narrow(1, h_size, h_size);
      auto cand =
          Act(gx.narrow(1, 2 * h_size, h_size) + r * gh.narrow(1, 2 * h_size, h_size), relu);
      h = t == 0 ? cand - z * cand : cand + z * (h - cand);
    } else {
      auto gh = t == 0 ? bhh_rz.expand({n, 2 * h_size}) : torch::addmm(bhh_rz, h, whh_rz_t);
      auto rz = Gate(gx.narrow(1, 0, 2 * h_size) + gh, hard);
      auto r = rz.narrow(1, 0, h_size), z = rz.narrow(1, h_size, h_size);
      auto hn = t == 0 ? bhh_n.expand({n, h_size}) : torch::addmm(bhh_n, r * h, whh_n_t);
      auto cand = Act(gx.narrow(1, 2 * h_size, h_size) + hn, relu);
      h = t == 0 ? cand - z * cand : cand + z * (h - cand);
    }
    if (sequence) outputs.push_back(h);
  }
  return sequence ? torch::stack(outputs, 1) : h;
}

std::shared_ptr<SedNet> MakeNet(ModelKind kind, const HyperParams& hp, int64_t window_blocks,
                                int64_t features) {
  torch::NoGradGuard no_grad;
  switch (kind) {
    case ModelKind::kLogReg:
      return std::make_shared<LogRegNet>(window_blocks * features);
    case ModelKind::kDnn:
      return std::make_shared<DnnNet>(hp, window_blocks * features);
    case ModelKind::kGru:
      return std::make_shared<RecurrentNet>(false, hp, features);
    case ModelKind::kLstm:
      return std::make_shared<RecurrentNet>(true, hp, features);
  }
  return nullptr;
}

}  // namespace sed::models
