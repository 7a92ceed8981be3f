#pragma once
// The four model kinds of the paper (section 5) and every hyper-parameter of their training. The
// defaults are sedmon's (the `sedmon` preset). Where the paper states a value they take it (2
// layers of 32 then 2 units, ReLU, dropout 0.1, RMSprop, class weights, at most 100 epochs, early
// stopping on validation accuracy, logistic regression with L2 and C = 1); where it is silent they
// are our choices (patience 10 with the best epoch restored, sigmoid gates, L-BFGS to convergence).
// `--protocol paper` (train/eval/include/sedmon/protocol.h) is the literal reading.
// Thread-safety: values; no shared state.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "sedmon/status.h"

namespace sed::models {

enum class ModelKind { kLogReg, kDnn, kGru, kLstm };

// "lr", "dnn", "gru", "lstm" (the names ModelKindName returns).
StatusOr<ModelKind> ParseModelKind(std::string_view name);
const char* ModelKindName(ModelKind kind);
bool IsRecurrent(ModelKind kind);

struct HyperParams {
  // Networks.
  int hidden1 = 32;                 // units of layer 1
  int hidden2 = 2;                  // units of layer 2 (= the 2 softmax inputs in the paper)
  std::string activation = "relu";  // "relu" | "tanh": DNN hidden activation; GRU/LSTM cell
                                    // candidate and output nonlinearity (gates stay sigmoid)
  double dropout = 0.1;             // probability; where: dropout_at
  // Choices the paper leaves open (docs/models.md, "What the paper leaves open"). The defaults are
  // sedmon's; `--protocol paper` (train/eval/include/sedmon/protocol.h) resolves them to the
  // reading of the paper's Keras that the table documents.
  std::string recurrent_activation = "sigmoid";  // GRU/LSTM gates: "sigmoid" | "hard_sigmoid"
                                                 // (Keras 2.2: clip(0.2 x + 0.5, 0, 1))
  bool gru_reset_after = true;      // r applied after W_hh h (torch.nn.GRU) or before (Keras 2.2)
  std::string rnn_bias = "double";  // GRU/LSTM: "double" (b_ih and b_hh, torch's) or "single"
                                    // (b_hh held at 0 and not trained: Keras 2.2's one bias)
  std::string head = "relu2";       // "relu2": softmax straight over layer 2's outputs;
                                    // "dense": a Dense(2) layer (out_w, out_b) after layer 2
  std::string dropout_at = "between";  // "between" layers 1 and 2 | "after_each" hidden layer |
                                       // "inputs" of each layer (Keras `dropout=`)
  std::string rnn_impl = "fused";      // GRU/LSTM: "fused" layer (models/fused_rnn.h), "libtorch"
  double learning_rate = 1e-3;         // RMSprop
  double rmsprop_alpha = 0.9;          // Keras rho
  double rmsprop_eps = 1e-7;           // Keras epsilon
  int batch_size = 32;
  int max_epochs = 100;
  int patience = 10;                           // epochs without improvement before stopping
  bool restore_best_weights = true;            // keep the best epoch's weights (Keras: false)
  std::string early_stop_metric = "accuracy";  // "accuracy" | "balanced_accuracy" | "loss"
  // A window whose two logits are equal (p == threshold): "sed" decides SED, "engaged" decides
  // engaged (Keras's argmax with SED as class 1), at validation, test, predict and in the daemon.
  std::string tie_rule = "sed";
  // Logistic regression (scikit-learn semantics).
  double lr_c = 1.0;  // inverse L2 strength: loss = C * sum(w_i * logloss_i) + |w|^2/2
  // "lbfgs": the objective above (intercept not penalised) by L-BFGS in float64;
  // "liblinear": liblinear's objective (the intercept penalised as a weight of a feature of value
  // 1, scikit-learn's intercept_scaling) by dual coordinate descent (models/logreg_dual.h).
  std::string lr_solver = "lbfgs";
  int lbfgs_max_iter = 500;
  double lbfgs_tol = 1e-6;        // on max |gradient| of the objective divided by N
  int liblinear_max_iter = 1000;  // passes over the data
  double liblinear_tol = 1e-4;    // on the dual's largest projected gradient (liblinear's eps)
  // Both.
  bool class_weights = true;  // 'balanced': w_c = N / (2 N_c) from the training labels
  uint64_t seed = 1;
  int threads = 2;  // torch::set_num_threads during training

  nlohmann::json ToJson() const;
  // Reads the keys ToJson writes; missing keys keep their defaults, unknown keys are an error.
  static StatusOr<HyperParams> FromJson(const nlohmann::json& j);
  // Ranges and enumerations (names the bad field).
  Status Validate() const;
};

// Whether the nets have the output layer out_w, out_b (docs/models.md).
inline bool HasOutputLayer(const HyperParams& hp) { return hp.head == "dense" || hp.hidden2 != 2; }

}  // namespace sed::models
