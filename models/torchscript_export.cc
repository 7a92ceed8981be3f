#include "sedmon/torchscript_export.h"

#include <fstream>
#include <sstream>

#include "networks.h"
#include "sedmon/atomic_file.h"
#include "sedmon/features.h"
#include "sedmon/version.h"

namespace sed::models {
namespace {

// The source is fixed text: one template per kind, and for each option of the architecture one of
// two fixed methods (gate, act, head, the GRU's candidate), so that what runs is readable as
// written here and each option is written once. Sizes come from the module itself (its
// window_blocks attribute, its tensors' shapes), never from text substitution.
constexpr char kForward[] = R"JIT(
def forward(self, x):
    x = x.float()
    if x.dim() != 3 or x.size(1) != self.window_blocks or x.size(2) != self.norm_mean.size(0):
        assert False, "sedmon model: windows must be [batch, {}, {}]".format(self.window_blocks, self.norm_mean.size(0))
    x = torch.where(torch.isnan(x), self.norm_mean, x)
    x = (x - self.norm_mean) / self.norm_std
    z = self.logits(x)
    return torch.sigmoid(self.calib_a * (z[:, 1] - z[:, 0]) + self.calib_b)
)JIT";

constexpr char kLogReg[] = R"JIT(
def logits(self, x):
    z = torch.addmv(self.lr_b, x.reshape([x.size(0), -1]), self.lr_w)
    return torch.stack([torch.zeros_like(z), z], 1)
)JIT";

constexpr char kDnn[] = R"JIT(
def logits(self, x):
    h = self.act(torch.addmm(self.l1_b, x.reshape([x.size(0), -1]), self.l1_w.t()))
    h = self.act(torch.addmm(self.l2_b, h, self.l2_w.t()))
    return self.head(h)
)JIT";

constexpr char kRecurrent[] = R"JIT(
def logits(self, x):
    s = self.layer(x, self.l1_w_ih, self.l1_w_hh, self.l1_b_ih, self.l1_b_hh, True)
    h = self.layer(s, self.l2_w_ih, self.l2_w_hh, self.l2_b_ih, self.l2_b_hh, False)
    return self.head(h)
)JIT";

constexpr char kLstmLayer[] = R"JIT(
def layer(self, x, w_ih, w_hh, b_ih, b_hh, sequence: bool):
    n = x.size(0)
    steps = x.size(1)
    hs = w_hh.size(1)
    xp = torch.addmm(b_ih + b_hh, x.reshape([n * steps, x.size(2)]), w_ih.t()).view([n, steps, 4 * hs])
    whh_t = w_hh.t()
    h = torch.zeros([n, hs], dtype=x.dtype)
    c = torch.zeros([n, hs], dtype=x.dtype)
    outs: List[torch.Tensor] = []
    for t in range(steps):
        gates = torch.addmm(xp.select(1, t), h, whh_t)
        if_ = self.gate(gates.narrow(1, 0, 2 * hs))
        i = if_.narrow(1, 0, hs)
        f = if_.narrow(1, hs, hs)
        g = self.act(gates.narrow(1, 2 * hs, hs))
        o = self.gate(gates.narrow(1, 3 * hs, hs))
        c = f * c + i * g
        h = o * self.act(c)
        if sequence:
            outs.append(h)
    if sequence:
        return torch.stack(outs, 1)
    return h
)JIT";

constexpr char kGruLayer[] = R"JIT(
def layer(self, x, w_ih, w_hh, b_ih, b_hh, sequence: bool):
    n = x.size(0)
    steps = x.size(1)
    hs = w_hh.size(1)
    xp = torch.addmm(b_ih, x.reshape([n * steps, x.size(2)]), w_ih.t()).view([n, steps, 3 * hs])
    h = torch.zeros([n, hs], dtype=x.dtype)
    outs: List[torch.Tensor] = []
    for t in range(steps):
        zc = self.gru_gates(xp.select(1, t), h, w_hh, b_hh, hs)
        z = zc[0]
        cand = zc[1]
        h = cand + z * (h - cand)
        if sequence:
            outs.append(h)
    if sequence:
        return torch.stack(outs, 1)
    return h
)JIT";

// The GRU step's z and candidate: reset after W_hh (torch.nn.GRU) or before it (Keras 2.2).
constexpr char kGruResetAfter[] = R"JIT(
def gru_gates(self, gx, h, w_hh, b_hh, hs: int) -> Tuple[torch.Tensor, torch.Tensor]:
    gh = torch.addmm(b_hh, h, w_hh.t())
    rz = self.gate(gx.narrow(1, 0, 2 * hs) + gh.narrow(1, 0, 2 * hs))
    r = rz.narrow(1, 0, hs)
    z = rz.narrow(1, hs, hs)
    return z, self.act(gx.narrow(1, 2 * hs, hs) + r * gh.narrow(1, 2 * hs, hs))
)JIT";
constexpr char kGruResetBefore[] = R"JIT(
def gru_gates(self, gx, h, w_hh, b_hh, hs: int) -> Tuple[torch.Tensor, torch.Tensor]:
    gh = torch.addmm(b_hh.narrow(0, 0, 2 * hs), h, w_hh.narrow(0, 0, 2 * hs).t())
    rz = self.gate(gx.narrow(1, 0, 2 * hs) + gh)
    r = rz.narrow(1, 0, hs)
    z = rz.narrow(1, hs, hs)
    hn = torch.addmm(b_hh.narrow(0, 2 * hs, hs), r * h, w_hh.narrow(0, 2 * hs, hs).t())
    return z, self.act(gx.narrow(1, 2 * hs, hs) + hn)
)JIT";

// The gates' nonlinearity: the logistic sigmoid, or Keras 2.2's hard_sigmoid.
constexpr char kGateSigmoid[] = R"JIT(
def gate(self, x):
    return torch.sigmoid(x)
)JIT";
constexpr char kGateHard[] = R"JIT(
def gate(self, x):
    return torch.clamp(0.2 * x + 0.5, 0.0, 1.0)
)JIT";

constexpr char kActRelu[] = R"JIT(
def act(self, x):
    return torch.relu(x)
)JIT";
constexpr char kActTanh[] = R"JIT(
def act(self, x):
    return torch.tanh(x)
)JIT";

// The logits: the last layer's 2 units, or a dense output layer on them (HasOutputLayer).
constexpr char kHeadNone[] = R"JIT(
def head(self, h):
    return h
)JIT";
constexpr char kHeadDense[] = R"JIT(
def head(self, h):
    return torch.addmm(self.out_b, h, self.out_w.t())
)JIT";

}  // namespace

Normalizer ToTorch(const sed::Normalizer& normalizer) {
  auto f32 = torch::TensorOptions().dtype(torch::kFloat32);
  const auto n = static_cast<int64_t>(normalizer.mean().size());
  return {torch::from_blob(const_cast<float*>(normalizer.mean().data()), {n}, f32).clone(),
          torch::from_blob(const_cast<float*>(normalizer.stddev().data()), {n}, f32).clone()};
}

namespace {

Status ValidateNormalizer(const Normalizer& norm, int64_t features) {
  for (const auto* t : {&norm.mean, &norm.stddev}) {
    if (!t->defined() || t->dim() != 1 || t->size(0) != features) {
      return Status::InvalidArgument("normalizer: mean and stddev must be [" +
                                     std::to_string(features) + "]");
    }
    if (!torch::isfinite(*t).all().item<bool>()) {
      return Status::InvalidArgument("normalizer: mean and stddev must be finite");
    }
  }
  if (!norm.stddev.gt(0).all().item<bool>()) {
    return Status::InvalidArgument("normalizer: stddev must be > 0 for every feature");
  }
  return Status::Ok();
}

}  // namespace

std::string TorchScriptSource(const TrainedModel& model) {
  const HyperParams& hp = model.params();
  std::string src = kForward;
  if (model.kind() == ModelKind::kLogReg) return src + kLogReg;
  src += model.kind() == ModelKind::kDnn ? kDnn : kRecurrent;
  if (model.kind() == ModelKind::kLstm) src += kLstmLayer;
  if (model.kind() == ModelKind::kGru) {
    src += kGruLayer;
    src += hp.gru_reset_after ? kGruResetAfter : kGruResetBefore;
  }
  if (model.kind() != ModelKind::kDnn) {
    src += hp.recurrent_activation == "hard_sigmoid" ? kGateHard : kGateSigmoid;
  }
  src += hp.activation == "relu" ? kActRelu : kActTanh;
  src += HasOutputLayer(hp) ? kHeadDense : kHeadNone;
  return src;
}

StatusOr<torch::jit::Module> BuildTorchScript(const TrainedModel& model, const Normalizer& norm) {
  SED_RETURN_IF_ERROR(ValidateNormalizer(norm, model.features()));
  try {
    torch::jit::Module m("__torch__.sedmon.SedModel");
    for (auto& [name, value] : model.NamedParameters()) {
      m.register_parameter(name, value.requires_grad_(false), /*is_buffer=*/false);
    }
    m.register_buffer("norm_mean", norm.mean.detach().to(torch::kFloat32).contiguous().clone());
    m.register_buffer("norm_std", norm.stddev.detach().to(torch::kFloat32).contiguous().clone());
    m.register_buffer("calib_a", torch::tensor(static_cast<float>(model.calib_a())));
    m.register_buffer("calib_b", torch::tensor(static_cast<float>(model.calib_b())));
    m.register_attribute("window_blocks", c10::IntType::get(),
                         static_cast<int64_t>(model.window_blocks()));
    m.define(TorchScriptSource(model));
    m.eval();
    return m;
  } catch (const c10::Error& e) {
    return Status::Internal(std::string("building the TorchScript module: ") +
                            e.what_without_backtrace());
  } catch (const std::exception& e) {  // torch::jit::ErrorReport: a bug in our source
    return Status::Internal(std::string("compiling the TorchScript source: ") + e.what());
  }
}

Status ExportTorchScript(const TrainedModel& model, const Normalizer& norm, ModelInfo info,
                         const std::string& path) {
  if (info.spec.blocks() != model.window_blocks()) {
    return Status::InvalidArgument("export " + path + ": the model's window has " +
                                   std::to_string(model.window_blocks()) +
                                   " blocks, the ModelInfo's tau " + std::to_string(info.spec.tau) +
                                   " s gives " + std::to_string(info.spec.blocks()));
  }
  SED_ASSIGN_OR_RETURN(torch::jit::Module m, BuildTorchScript(model, norm));
  // What comes from the trained model; the caller's fields stay.
  const HyperParams& hp = model.params();
  info.kind = ModelKindName(model.kind());
  info.window_blocks = model.window_blocks();
  info.features = static_cast<int>(model.features());
  info.hyper_params = hp.ToJson();
  info.architecture = {hp.activation,           hp.hidden1,         hp.hidden2,
                       hp.recurrent_activation, hp.gru_reset_after, hp.head};
  info.temperature = model.temperature();
  info.calibration.a = model.calib_a();
  info.calibration.b = model.calib_b();
  info.threshold = model.decision_threshold();
  info.tie_rule = model.tie_rule();
  info.parameters.clear();
  for (auto& [name, value] : model.NamedParameters()) info.parameters[name] = value.sizes().vec();
  info.sedmon_version = sed::Version();
  // The one reader must take what the one writer writes: a caller's bad field (an invalid window,
  // a foreign format) is refused here, not when the daemon loads the file.
  const nlohmann::json metadata = info.ToJson();
  SED_RETURN_IF_ERROR(ModelInfo::FromJson(metadata, "export " + path).status());
  std::ostringstream out;
  try {
    torch::jit::ExtraFilesMap extra{{kMetadataFile, metadata.dump(2)}};
    m.save(out, extra);
  } catch (const c10::Error& e) {
    return Status::Internal("export " + path + ": serialising: " + e.what_without_backtrace());
  }
  // The one writer of sed_base (temporary file beside `path`, fsync, rename, fsync of the folder).
  return WriteFileAtomically(path, std::string_view(out.str()));
}

}  // namespace sed::models
