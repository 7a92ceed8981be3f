// WriteUntrainedDnn: a DNN with its initial (seeded, untrained) weights, exported to TorchScript as
// train_sed exports a model, for the tests that need a daemon to serve something: they test the
// daemon, not what a model learned. In one .cc so that those tests do not each parse LibTorch's
// headers (about 15 s of compilation apiece). Thread-compatible; writes only `path`.
#ifndef SEDMON_TESTS_INFER_UNTRAINED_MODEL_H_
#define SEDMON_TESTS_INFER_UNTRAINED_MODEL_H_

#include <cstdint>
#include <string>

#include "sedmon/status.h"

namespace sed {

// A window of tau_seconds (eta 0), hidden layers of hidden1 then hidden2 units, weights from seed.
Status WriteUntrainedDnn(const std::string& path, double tau_seconds, int hidden1, int hidden2,
                         uint64_t seed);

}  // namespace sed

#endif  // SEDMON_TESTS_INFER_UNTRAINED_MODEL_H_
