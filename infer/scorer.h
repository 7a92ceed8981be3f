#pragma once
// The model behind the daemon, as the protocol layer sees it: a Scorer turns one raw window
// ([spec.blocks() x 96] row-major, NaN where missing) into a calibrated p(SED). The daemon's
// sessions only call Score; how it is computed (TorchScript today, an Eigen fast path or a
// cross-session batcher later, issue 6) is the Scorer's business.
// A ServedModel bundles a Scorer with what the Welcome tells the client (id, window, threshold).
// Thread-safety: Score may be called from any thread; implementations serialise what must be.

#include <memory>
#include <mutex>
#include <string>

#include "infer/serving_model.h"
#include "infer/status.h"
#include "infer/window.h"

namespace sed {

class Scorer {
 public:
  virtual ~Scorer() = default;
  // REQUIRES: window holds spec().blocks() x kNumBlockFeatures floats.
  virtual StatusOr<float> Score(const float* window) = 0;
};

// ServingModel::Predict with a batch of one. TorchScript modules are not safe to run from several
// threads at once, so calls are serialised by a mutex (one module per process).
class TorchScriptScorer : public Scorer {
 public:
  explicit TorchScriptScorer(ServingModel model) : model_(std::move(model)) {}
  StatusOr<float> Score(const float* window) override;

 private:
  std::mutex mu_;
  ServingModel model_;
};

struct ServedModel {
  std::string id;    // ServingModel::id
  std::string kind;  // lr, dnn, gru, lstm
  std::string path;  // file it was loaded from ("" for test models)
  WindowSpec spec;
  double threshold = 0.5;
  std::shared_ptr<Scorer> scorer;
};

// Loads an exported model (LoadServingModel) behind a TorchScriptScorer.
StatusOr<std::shared_ptr<const ServedModel>> LoadServedModel(const std::string& path);

}  // namespace sed
