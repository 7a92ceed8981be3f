#include "fused_rnn.h"

#include <Eigen/Core>
#include <vector>

#include "sedmon/cell_kernel.h"

namespace sed::models {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;
using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMat = Eigen::Map<const RowMat>;
// Step t of a batch-major [N, T, C] buffer as an [N, C] matrix: row n starts at (n*T + t)*C.
using CStepMat = Eigen::Map<const RowMat, 0, Eigen::OuterStride<>>;

// The options travel through autograd's saved data as one integer.
constexpr int64_t kLstm = 1, kRelu = 2, kHard = 4, kResetAfter = 8, kSequence = 16;

class FusedRecurrent : public torch::autograd::Function<FusedRecurrent> {
 public:
  // Saved for backward, all float32: `act` [N*T, G*H] the activated gates (batch-major rows n*T+t),
  // `deriv` their derivatives, `hs` [T+1, N, H] the states with hs[0] = 0, and per kind
  // LSTM: `cs` [T+1, N, H] the cells, `ac`/`dac` [T, N, H] act(c) and act'(c);
  // GRU: `aux` [T, N, H] = W_hn h + b_hn (reset_after) or r * h (not).
  static torch::Tensor forward(AutogradContext* ctx, torch::Tensor x_in, torch::Tensor w_ih_in,
                               torch::Tensor w_hh_in, torch::Tensor b_ih_in, torch::Tensor b_hh_in,
                               int64_t flags) {
    const bool lstm = flags & kLstm, relu = flags & kRelu, hard = flags & kHard;
    const bool reset_after = flags & kResetAfter, sequence = flags & kSequence;
    auto x = x_in.contiguous(), w_ih = w_ih_in.contiguous(), w_hh = w_hh_in.contiguous();
    auto b_ih = b_ih_in.contiguous(), b_hh = b_hh_in.contiguous();
    const int64_t n = x.size(0), steps = x.size(1), in = x.size(2);
    const int64_t h = w_hh.size(1), gh = w_hh.size(0);
    // The input projection of every step is one BLAS product, as in RecurrentLayer.
    auto act = torch::addmm(lstm ? b_ih + b_hh : b_ih, x.view({n * steps, in}), w_ih.t());
    auto deriv = torch::empty_like(act);
    auto hs = torch::zeros({steps + 1, n, h}, x.options());
    torch::Tensor cs, ac, dac, aux;
    if (lstm) {
      cs = torch::zeros({steps + 1, n, h}, x.options());
      ac = torch::empty({steps, n, h}, x.options());
      dac = torch::empty({steps, n, h}, x.options());
    } else {
      aux = torch::empty({steps, n, h}, x.options());
    }
    // Each step through the one kernel (sedmon/cell_kernel.h), which also records the
    // derivatives below; step t of batch row i is row i * steps + t of `act`.
    const kernel::Cell cell{lstm, relu, hard, reset_after, static_cast<int>(h)};
    std::vector<float> scratch(kernel::StepScratch(cell, static_cast<int>(n)));
    const auto w_hh_t = w_hh.t().contiguous();  // as the kernel takes it
    float* const a_base = act.data_ptr<float>();
    float* const d_base = deriv.data_ptr<float>();
    float* const h_base = hs.data_ptr<float>();
    float* const c_base = lstm ? cs.data_ptr<float>() : nullptr;
    for (int64_t t = 0; t < steps; ++t) {
      const int64_t at = t * n * h;
      kernel::Trace trace;
      trace.deriv = d_base + t * gh;
      if (lstm) {
        trace.ac = ac.data_ptr<float>() + at;
        trace.dac = dac.data_ptr<float>() + at;
      } else {
        trace.aux = aux.data_ptr<float>() + at;
      }
      kernel::Step(cell, w_hh_t.data_ptr<float>(), b_hh.data_ptr<float>(), static_cast<int>(n),
                   t == 0, a_base + t * gh, steps * gh, h_base + at, lstm ? c_base + at : nullptr,
                   h_base + at + n * h, lstm ? c_base + at + n * h : nullptr, scratch.data(),
                   &trace);
    }
    ctx->save_for_backward({x, w_ih, w_hh});
    ctx->saved_data["flags"] = flags;
    ctx->saved_data["need_dx"] = x_in.requires_grad();
    ctx->saved_data["act"] = act;
    ctx->saved_data["deriv"] = deriv;
    ctx->saved_data["hs"] = hs;
    if (lstm) {
      ctx->saved_data["cs"] = cs;
      ctx->saved_data["ac"] = ac;
      ctx->saved_data["dac"] = dac;
    } else {
      ctx->saved_data["aux"] = aux;
    }
    // A fresh tensor, not a view of the saved states.
    return sequence ? hs.narrow(0, 1, steps).transpose(0, 1).contiguous() : hs[steps].clone();
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const int64_t flags = ctx->saved_data["flags"].toInt();
    const bool lstm = flags & kLstm, reset_after = flags & kResetAfter;
    const bool sequence = flags & kSequence;
    const auto saved = ctx->get_saved_variables();
    const auto &x = saved[0], &w_ih = saved[1], &w_hh = saved[2];
    const auto act = ctx->saved_data["act"].toTensor();
    const auto deriv = ctx->saved_data["deriv"].toTensor();
    const auto hs = ctx->saved_data["hs"].toTensor();
    const int64_t n = x.size(0), steps = x.size(1), in = x.size(2);
    const int64_t h = w_hh.size(1), gh = w_hh.size(0);
    const auto grad = grads[0].contiguous();
    const float* const g_base = grad.data_ptr<float>();
    const float* const a_base = act.data_ptr<float>();
    const float* const d_base = deriv.data_ptr<float>();
    const float* const h_base = hs.data_ptr<float>();
    const CMat whh(w_hh.data_ptr<float>(), gh, h);
    // d loss / d pre-activation of every gate, batch-major like `act`: its product with x and
    // w_ih gives dW_ih and dx in one BLAS call each.
    auto dxp = torch::empty({n * steps, gh}, x.options());
    float* const dp_base = dxp.data_ptr<float>();
    RowMat dwhh = RowMat::Zero(gh, h);
    Eigen::RowVectorXf dbhh = Eigen::RowVectorXf::Zero(gh);  // GRU; LSTM's equals db_ih
    RowMat dh = RowMat::Zero(n, h), dc = RowMat::Zero(n, h), dhp(n, h), drh(n, h);
    RowMat dgh(n, gh);  // d loss / d (the recurrent term of each gate row) at step t
    const float *cs = nullptr, *ac = nullptr, *dac = nullptr, *aux = nullptr;
    torch::Tensor keep[4];
    if (lstm) {
      keep[0] = ctx->saved_data["cs"].toTensor();
      keep[1] = ctx->saved_data["ac"].toTensor();
      keep[2] = ctx->saved_data["dac"].toTensor();
      cs = keep[0].data_ptr<float>(), ac = keep[1].data_ptr<float>();
      dac = keep[2].data_ptr<float>();
    } else {
      keep[3] = ctx->saved_data["aux"].toTensor();
      aux = keep[3].data_ptr<float>();
    }
    for (int64_t t = steps - 1; t >= 0; --t) {
      if (sequence || t == steps - 1) {
        for (int64_t i = 0; i < n; ++i) {
          const float* g = sequence ? g_base + (i * steps + t) * h : g_base + i * h;
          for (int64_t k = 0; k < h; ++k) dh(i, k) += g[k];
        }
      }
      const float* hp = h_base + t * n * h;
      const CMat h_prev(hp, n, h);
      const CStepMat dp_t(dp_base + t * gh, n, gh, Eigen::OuterStride<>(steps * gh));
      if (lstm) {
        const float* cp = cs + t * n * h;
        const float* acp = ac + t * n * h;
        const float* dacp = dac + t * n * h;
        for (int64_t i = 0; i < n; ++i) {
          const float* a = a_base + (i * steps + t) * gh;
          const float* d = d_base + (i * steps + t) * gh;
          float* dp = dp_base + (i * steps + t) * gh;
          for (int64_t k = 0; k < h; ++k) {
            const int64_t e = i * h + k;
            const float dhv = dh(i, k);
            const float dcv = dc(i, k) + dhv * a[3 * h + k] * dacp[e];
            dp[k] = dcv * a[2 * h + k] * d[k];
            dp[h + k] = dcv * cp[e] * d[h + k];
            dp[2 * h + k] = dcv * a[k] * d[2 * h + k];
            dp[3 * h + k] = dhv * acp[e] * d[3 * h + k];
            dc(i, k) = dcv * a[h + k];
          }
        }
        if (t > 0) {
          dwhh.noalias() += dp_t.transpose() * h_prev;
          dh.noalias() = dp_t * whh;
        }
        continue;
      }
      const float* auxp = aux + t * n * h;
      // Shared by both GRU variants: h' = n + z (h - n).
      for (int64_t i = 0; i < n; ++i) {
        const float* a = a_base + (i * steps + t) * gh;
        const float* d = d_base + (i * steps + t) * gh;
        float* dp = dp_base + (i * steps + t) * gh;
        for (int64_t k = 0; k < h; ++k) {
          const int64_t e = i * h + k;
          const float dhv = dh(i, k), z = a[h + k], cand = a[2 * h + k];
          const float dpn = (dhv - dhv * z) * d[2 * h + k];
          const float dpz = dhv * (hp[e] - cand) * d[h + k];
          dhp(i, k) = dhv * z;
          dp[h + k] = dpz, dp[2 * h + k] = dpn;
          dgh(i, h + k) = dpz;
          if (reset_after) {
            const float dpr = dpn * auxp[e] * d[k];  // n = act(. + r * gh_n)
            dp[k] = dpr;
            dgh(i, k) = dpr;
            dgh(i, 2 * h + k) = dpn * a[k];
          } else {
            dgh(i, 2 * h + k) = dpn;
          }
        }
      }
      if (!reset_after) {
        if (t > 0) {
          // n = act(. + W_hn (r * h) + b_hn): back through the product to r and h.
          drh.noalias() = dgh.rightCols(h) * whh.bottomRows(h);
          dwhh.bottomRows(h).noalias() += dgh.rightCols(h).transpose() * CMat(auxp, n, h);
        }
        for (int64_t i = 0; i < n; ++i) {
          const float* a = a_base + (i * steps + t) * gh;
          const float* d = d_base + (i * steps + t) * gh;
          float* dp = dp_base + (i * steps + t) * gh;
          for (int64_t k = 0; k < h; ++k) {
            // At t = 0 the state is 0 and r is not used.
            const float dpr = t > 0 ? drh(i, k) * hp[i * h + k] * d[k] : 0.f;
            if (t > 0) dhp(i, k) += drh(i, k) * a[k];
            dp[k] = dpr;
            dgh(i, k) = dpr;
          }
        }
      }
      dbhh += dgh.colwise().sum();
      if (t > 0) {
        if (reset_after) {
          dwhh.noalias() += dgh.transpose() * h_prev;
          dh.noalias() = dgh * whh;
        } else {
          dwhh.topRows(2 * h).noalias() += dgh.leftCols(2 * h).transpose() * h_prev;
          dh.noalias() = dgh.leftCols(2 * h) * whh.topRows(2 * h);
        }
        dh += dhp;
      }
    }
    auto dw_ih = dxp.t().mm(x.view({n * steps, in}));
    auto db_ih = dxp.sum(0);
    auto dw_hh = torch::from_blob(dwhh.data(), {gh, h}, x.options()).clone();
    auto db_hh = lstm ? db_ih.clone() : torch::from_blob(dbhh.data(), {gh}, x.options()).clone();
    torch::Tensor dx;
    if (ctx->saved_data["need_dx"].toBool()) dx = dxp.mm(w_ih).view({n, steps, in});
    return {dx, dw_ih, dw_hh, db_ih, db_hh, torch::Tensor()};
  }
};

}  // namespace

bool FusedRecurrentSupports(const torch::Tensor& x, const torch::Tensor& w_ih) {
  return x.dim() == 3 && x.scalar_type() == torch::kFloat && w_ih.scalar_type() == torch::kFloat &&
         x.device().is_cpu() && w_ih.device().is_cpu() && x.size(0) >= 1 && x.size(1) >= 1;
}

torch::Tensor FusedRecurrentForward(const CellOptions& cell, const torch::Tensor& x,
                                    const torch::Tensor& w_ih, const torch::Tensor& w_hh,
                                    const torch::Tensor& b_ih, const torch::Tensor& b_hh,
                                    bool sequence) {
  const int64_t flags = (cell.lstm ? kLstm : 0) | (cell.relu ? kRelu : 0) |
                        (cell.hard_sigmoid ? kHard : 0) | (cell.reset_after ? kResetAfter : 0) |
                        (sequence ? kSequence : 0);
  return FusedRecurrent::apply(x, w_ih, w_hh, b_ih, b_hh, flags);
}

}  // namespace sed::models
