#include "models/networks.h"

#include <cmath>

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

// Optional output layer when hidden2 != 2.
struct OutputLayer {
  torch::Tensor w, b;
  void Register(torch::nn::Module* m, int64_t h2) {
    if (h2 == 2) return;
    w = m->register_parameter("out_w", Glorot(2, h2));
    b = m->register_parameter("out_b", torch::zeros({2}));
  }
  torch::Tensor Apply(const torch::Tensor& h) const {
    return w.defined() ? torch::addmm(b, h, w.t()) : h;
  }
};

class DnnNet : public SedNet {
 public:
  DnnNet(const HyperParams& hp, int64_t dim) : relu_(hp.activation == "relu"), p_(hp.dropout) {
    l1_w_ = register_parameter("l1_w", Glorot(hp.hidden1, dim));
    l1_b_ = register_parameter("l1_b", torch::zeros({hp.hidden1}));
    l2_w_ = register_parameter("l2_w", Glorot(hp.hidden2, hp.hidden1));
    l2_b_ = register_parameter("l2_b", torch::zeros({hp.hidden2}));
    out_.Register(this, hp.hidden2);
  }
  torch::Tensor forward(const torch::Tensor& x) override {
    auto h = Act(torch::addmm(l1_b_, x.reshape({x.size(0), -1}), l1_w_.t()), relu_);
    h = torch::dropout(h, p_, is_training());
    h = Act(torch::addmm(l2_b_, h, l2_w_.t()), relu_);
    return out_.Apply(h);
  }

 private:
  bool relu_;
  double p_;
  torch::Tensor l1_w_, l1_b_, l2_w_, l2_b_;
  OutputLayer out_;
};

class RecurrentNet : public SedNet {
 public:
  RecurrentNet(bool lstm, const HyperParams& hp, int64_t features) : p_(hp.dropout) {
    const bool relu = hp.activation == "relu";
    l1_ = register_module("l1", std::make_shared<RecurrentLayer>(lstm, features, hp.hidden1, relu));
    l2_ =
        register_module("l2", std::make_shared<RecurrentLayer>(lstm, hp.hidden1, hp.hidden2, relu));
    out_.Register(this, hp.hidden2);
  }
  torch::Tensor forward(const torch::Tensor& x) override {
    auto seq = l1_->forward(x, /*sequence=*/true);
    seq = torch::dropout(seq, p_, is_training());
    return out_.Apply(l2_->forward(seq, /*sequence=*/false));
  }

 private:
  double p_;
  std::shared_ptr<RecurrentLayer> l1_, l2_;
  OutputLayer out_;
};

}  // namespace

RecurrentLayer::RecurrentLayer(bool lstm, int64_t input_size, int64_t hidden, bool relu)
    : lstm_(lstm), relu_(relu), hidden_(hidden) {
  const int64_t g = lstm ? 4 : 3;
  w_ih = register_parameter("w_ih", Glorot(g * hidden, input_size));
  auto rec = torch::empty({g * hidden, hidden});
  torch::nn::init::orthogonal_(rec);
  w_hh = register_parameter("w_hh", rec);
  auto b = torch::zeros({g * hidden});
  if (lstm) b.narrow(0, hidden, hidden).fill_(1.0);  // Keras unit_forget_bias
  b_ih = register_parameter("b_ih", b);
  b_hh = register_parameter("b_hh", torch::zeros({g * hidden}));
}

torch::Tensor RecurrentLayer::forward(const torch::Tensor& x, bool sequence) {
  const int64_t n = x.size(0), steps = x.size(1), in = x.size(2), h_size = hidden_;
  const int64_t g = lstm_ ? 4 : 3;
  // LSTM: both biases fold into the input projection; GRU keeps b_hh inside r * (.).
  auto bias = lstm_ ? b_ih + b_hh : b_ih;
  auto xp = torch::addmm(bias, x.reshape({n * steps, in}), w_ih.t()).view({n, steps, g * h_size});
  auto whh_t = w_hh.t();
  std::vector<torch::Tensor> outputs;
  if (sequence) outputs.reserve(steps);
  torch::Tensor h, c;
  for (int64_t t = 0; t < steps; ++t) {
    auto gx = xp.select(1, t);
    if (lstm_) {
      auto gates = t == 0 ? gx : torch::addmm(gx, h, whh_t);
      auto ifo_i = torch::sigmoid(gates.narrow(1, 0, 2 * h_size));
      auto i = ifo_i.narrow(1, 0, h_size), f = ifo_i.narrow(1, h_size, h_size);
      auto cand = Act(gates.narrow(1, 2 * h_size, h_size), relu_);
      auto o = torch::sigmoid(gates.narrow(1, 3 * h_size, h_size));
      c = t == 0 ? i * cand : f * c + i * cand;
      h = o * Act(c, relu_);
    } else {
      auto gh = t == 0 ? b_hh.expand({n, g * h_size}) : torch::addmm(b_hh, h, whh_t);
      auto rz = torch::sigmoid(gx.narrow(1, 0, 2 * h_size) + gh.narrow(1, 0, 2 * h_size));
      auto r = rz.narrow(1, 0, h_size), z = rz.narrow(1, h_size, h_size);
      auto cand =
          Act(gx.narrow(1, 2 * h_size, h_size) + r * gh.narrow(1, 2 * h_size, h_size), relu_);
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
