#include "sedmon/hyper_params.h"

#include <set>

namespace sed::models {

StatusOr<ModelKind> ParseModelKind(std::string_view name) {
  if (name == "lr") return ModelKind::kLogReg;
  if (name == "dnn") return ModelKind::kDnn;
  if (name == "gru") return ModelKind::kGru;
  if (name == "lstm") return ModelKind::kLstm;
  return Status::InvalidArgument("model kind '" + std::string(name) +
                                 "': expected one of lr, dnn, gru, lstm");
}

const char* ModelKindName(ModelKind kind) {
  switch (kind) {
    case ModelKind::kLogReg:
      return "lr";
    case ModelKind::kDnn:
      return "dnn";
    case ModelKind::kGru:
      return "gru";
    case ModelKind::kLstm:
      return "lstm";
  }
  return "?";
}

bool IsRecurrent(ModelKind kind) { return kind == ModelKind::kGru || kind == ModelKind::kLstm; }

nlohmann::json HyperParams::ToJson() const {
  return {{"hidden1", hidden1},
          {"hidden2", hidden2},
          {"activation", activation},
          {"dropout", dropout},
          {"recurrent_activation", recurrent_activation},
          {"gru_reset_after", gru_reset_after},
          {"rnn_bias", rnn_bias},
          {"head", head},
          {"dropout_at", dropout_at},
          {"rnn_impl", rnn_impl},
          {"learning_rate", learning_rate},
          {"rmsprop_alpha", rmsprop_alpha},
          {"rmsprop_eps", rmsprop_eps},
          {"batch_size", batch_size},
          {"max_epochs", max_epochs},
          {"patience", patience},
          {"restore_best_weights", restore_best_weights},
          {"early_stop_metric", early_stop_metric},
          {"tie_rule", tie_rule},
          {"lr_c", lr_c},
          {"lr_solver", lr_solver},
          {"lbfgs_max_iter", lbfgs_max_iter},
          {"lbfgs_tol", lbfgs_tol},
          {"liblinear_max_iter", liblinear_max_iter},
          {"liblinear_tol", liblinear_tol},
          {"class_weights", class_weights},
          {"seed", seed},
          {"threads", threads}};
}

namespace {

template <typename T>
Status Read(const nlohmann::json& j, const char* key, T* out) {
  auto it = j.find(key);
  if (it == j.end()) return Status::Ok();
  try {
    *out = it->get<T>();
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(std::string("hyper-parameter '") + key + "': " + e.what());
  }
  return Status::Ok();
}

}  // namespace

StatusOr<HyperParams> HyperParams::FromJson(const nlohmann::json& j) {
  if (!j.is_object()) return Status::InvalidArgument("hyper-parameters: expected a JSON object");
  HyperParams hp;
  const nlohmann::json known = hp.ToJson();
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!known.contains(it.key())) {
      return Status::InvalidArgument("hyper-parameters: unknown key '" + it.key() + "'");
    }
  }
  SED_RETURN_IF_ERROR(Read(j, "hidden1", &hp.hidden1));
  SED_RETURN_IF_ERROR(Read(j, "hidden2", &hp.hidden2));
  SED_RETURN_IF_ERROR(Read(j, "activation", &hp.activation));
  SED_RETURN_IF_ERROR(Read(j, "dropout", &hp.dropout));
  SED_RETURN_IF_ERROR(Read(j, "recurrent_activation", &hp.recurrent_activation));
  SED_RETURN_IF_ERROR(Read(j, "gru_reset_after", &hp.gru_reset_after));
  SED_RETURN_IF_ERROR(Read(j, "rnn_bias", &hp.rnn_bias));
  SED_RETURN_IF_ERROR(Read(j, "tie_rule", &hp.tie_rule));
  SED_RETURN_IF_ERROR(Read(j, "head", &hp.head));
  SED_RETURN_IF_ERROR(Read(j, "dropout_at", &hp.dropout_at));
  SED_RETURN_IF_ERROR(Read(j, "rnn_impl", &hp.rnn_impl));
  SED_RETURN_IF_ERROR(Read(j, "learning_rate", &hp.learning_rate));
  SED_RETURN_IF_ERROR(Read(j, "rmsprop_alpha", &hp.rmsprop_alpha));
  SED_RETURN_IF_ERROR(Read(j, "rmsprop_eps", &hp.rmsprop_eps));
  SED_RETURN_IF_ERROR(Read(j, "batch_size", &hp.batch_size));
  SED_RETURN_IF_ERROR(Read(j, "max_epochs", &hp.max_epochs));
  SED_RETURN_IF_ERROR(Read(j, "patience", &hp.patience));
  SED_RETURN_IF_ERROR(Read(j, "restore_best_weights", &hp.restore_best_weights));
  SED_RETURN_IF_ERROR(Read(j, "early_stop_metric", &hp.early_stop_metric));
  SED_RETURN_IF_ERROR(Read(j, "lr_c", &hp.lr_c));
  SED_RETURN_IF_ERROR(Read(j, "lr_solver", &hp.lr_solver));
  SED_RETURN_IF_ERROR(Read(j, "lbfgs_max_iter", &hp.lbfgs_max_iter));
  SED_RETURN_IF_ERROR(Read(j, "lbfgs_tol", &hp.lbfgs_tol));
  SED_RETURN_IF_ERROR(Read(j, "liblinear_max_iter", &hp.liblinear_max_iter));
  SED_RETURN_IF_ERROR(Read(j, "liblinear_tol", &hp.liblinear_tol));
  SED_RETURN_IF_ERROR(Read(j, "class_weights", &hp.class_weights));
  SED_RETURN_IF_ERROR(Read(j, "seed", &hp.seed));
  SED_RETURN_IF_ERROR(Read(j, "threads", &hp.threads));
  SED_RETURN_IF_ERROR(hp.Validate());
  return hp;
}

Status HyperParams::Validate() const {
  auto bad = [](const std::string& field, const std::string& expected) {
    return Status::InvalidArgument("hyper-parameter " + field + ": expected " + expected);
  };
  if (hidden1 < 1) return bad("hidden1", ">= 1");
  if (hidden2 < 1) return bad("hidden2", ">= 1");
  if (activation != "relu" && activation != "tanh") return bad("activation", "relu or tanh");
  if (!(dropout >= 0.0 && dropout < 1.0)) return bad("dropout", "in [0, 1)");
  if (recurrent_activation != "sigmoid" && recurrent_activation != "hard_sigmoid") {
    return bad("recurrent_activation", "sigmoid or hard_sigmoid");
  }
  if (head != "relu2" && head != "dense") return bad("head", "relu2 or dense");
  if (rnn_bias != "single" && rnn_bias != "double") return bad("rnn_bias", "single or double");
  if (tie_rule != "sed" && tie_rule != "engaged") return bad("tie_rule", "sed or engaged");
  static const std::set<std::string> kDropoutAt = {"between", "after_each", "inputs"};
  if (!kDropoutAt.count(dropout_at)) return bad("dropout_at", "between, after_each or inputs");
  if (rnn_impl != "libtorch" && rnn_impl != "fused") return bad("rnn_impl", "libtorch or fused");
  if (!(learning_rate > 0.0)) return bad("learning_rate", "> 0");
  if (!(rmsprop_alpha > 0.0 && rmsprop_alpha < 1.0)) return bad("rmsprop_alpha", "in (0, 1)");
  if (!(rmsprop_eps > 0.0)) return bad("rmsprop_eps", "> 0");
  if (batch_size < 1) return bad("batch_size", ">= 1");
  if (max_epochs < 1) return bad("max_epochs", ">= 1");
  if (patience < 0) return bad("patience", ">= 0");
  static const std::set<std::string> kMetrics = {"accuracy", "balanced_accuracy", "loss"};
  if (!kMetrics.count(early_stop_metric)) {
    return bad("early_stop_metric", "accuracy, balanced_accuracy or loss");
  }
  if (!(lr_c > 0.0)) return bad("lr_c", "> 0");
  if (lbfgs_max_iter < 1) return bad("lbfgs_max_iter", ">= 1");
  if (!(lbfgs_tol > 0.0)) return bad("lbfgs_tol", "> 0");
  if (lr_solver != "lbfgs" && lr_solver != "liblinear")
    return bad("lr_solver", "lbfgs or liblinear");
  if (liblinear_max_iter < 1) return bad("liblinear_max_iter", ">= 1");
  if (!(liblinear_tol > 0.0)) return bad("liblinear_tol", "> 0");
  if (threads < 1) return bad("threads", ">= 1");
  return Status::Ok();
}

}  // namespace sed::models
