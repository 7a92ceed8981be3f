#include "sedmon/protocol.h"

namespace sed {

nlohmann::json Protocol::ToJson() const {
  return {{"name", name},
          {"validation_fraction", validation_fraction},
          {"calibration", calibration},
          {"restarts", restarts},
          {"label_point", LabelPointName(label_point)},
          {"hyper_parameters", hp.ToJson()}};
}

std::vector<std::string> ProtocolNames() { return {"paper", "sedmon"}; }

StatusOr<Protocol> ProtocolPreset(std::string_view name) {
  Protocol p;
  p.name = std::string(name);
  if (name == "sedmon") return p;  // models::HyperParams' defaults
  if (name != "paper") {
    return Status::InvalidArgument("protocol '" + std::string(name) +
                                   "': expected paper or sedmon");
  }
  models::HyperParams& hp = p.hp;
  // "stop the training once the validation accuracy started to decrease": Keras EarlyStopping
  // (monitor='val_acc'), patience 0, restore_best_weights False (its default).
  hp.early_stop_metric = "accuracy";
  hp.patience = 0;
  hp.restore_best_weights = false;
  hp.max_epochs = 100;  // "We trained each model with 100 epochs"
  // RMSprop with Keras 2.2's defaults; the paper gives no batch size, so Keras's fit() default.
  hp.learning_rate = 1e-3;
  hp.rmsprop_alpha = 0.9;
  hp.rmsprop_eps = 1e-7;
  hp.batch_size = 32;
  hp.class_weights = true;
  hp.hidden1 = 32;
  hp.hidden2 = 2;
  hp.activation = "relu";
  hp.dropout = 0.1;
  // Keras 2.2's recurrent layers: hard_sigmoid gates, GRU reset_after=False.
  hp.recurrent_activation = "hard_sigmoid";
  hp.gru_reset_after = false;
  // Keras 2.2's LSTM and GRU(reset_after=False) have one bias vector; torch's two are redundant
  // there, and under RMSprop two redundant biases move the sum twice as fast.
  hp.rnn_bias = "single";
  // The architecture figure ("Many-to-One deep architecture with 2 layers") draws an
  // "Output layer (Softmax)" above "Hidden Layer 2 (2 units - ReLU)".
  hp.head = "dense";
  hp.dropout_at = "between";
  // "we used l2 regularization and the inverse of the regularization strength C set to 1", with
  // scikit-learn 0.20's other defaults: solver liblinear (intercept penalised, intercept_scaling
  // 1), tol 1e-4, max_iter 100. liblinear's primal (dual=False, the default) and dual solvers
  // minimise the same objective; sedmon has the dual one (docs/models.md).
  hp.lr_c = 1.0;
  hp.lr_solver = "liblinear";
  hp.lbfgs_max_iter = 100;
  hp.liblinear_max_iter = 100;
  hp.liblinear_tol = 1e-4;
  p.validation_fraction = 0.1;  // "We used 10% of the training data as a validation set"
  p.calibration = "none";       // the paper calibrates nothing
  p.restarts = 0;               // nor re-initialises a collapsed network
  // "y = 1, SED perceived at time t - eta" for "a window that ends at time t": a window's last
  // block ends at t, so the label is read at an instant that is a block's end (docs/models.md).
  p.label_point = LabelPoint::kEnd;
  // Keras's predicted class is the argmax of the softmax, which takes the first of two equal
  // outputs: class 0, engaged ("y = 1" is SED).
  hp.tie_rule = "engaged";
  return p;
}

}  // namespace sed
