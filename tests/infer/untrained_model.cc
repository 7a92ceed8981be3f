#include "tests/infer/untrained_model.h"

#include "sedmon/features.h"
#include "sedmon/model.h"
#include "sedmon/torchscript_export.h"

namespace sed {

Status WriteUntrainedDnn(const std::string& path, double tau_seconds, int hidden1, int hidden2,
                         uint64_t seed) {
  models::HyperParams hp;
  hp.hidden1 = hidden1;
  hp.hidden2 = hidden2;
  hp.seed = seed;
  const int blocks = static_cast<int>(tau_seconds / kBlockSeconds) + 1;
  auto m = models::TrainedModel::Create(models::ModelKind::kDnn, hp, blocks, kNumBlockFeatures);
  if (!m.ok()) return m.status();
  // Identity normalisation: the tests send raw values and compare the daemon with itself.
  models::Normalizer norm{torch::zeros({kNumBlockFeatures}), torch::ones({kNumBlockFeatures})};
  ModelInfo info;
  info.spec = WindowSpec{tau_seconds, 0.0};
  return models::ExportTorchScript(*m, norm, info, path);
}

}  // namespace sed
