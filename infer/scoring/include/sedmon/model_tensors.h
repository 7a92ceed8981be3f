#pragma once
// A model's tensors by name, as the fast path reads them (sedmon/fast_scorer.h): the exported
// TorchScript module's own attributes, copied out by sed_torchscript (ReadModelTensors in
// sedmon/torchscript_scorer.h), so that sed_scoring and everything above it need no LibTorch.
// Plain values: copies are deep. Thread-safety: none needed (immutable once filled).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace sed {

struct ModelTensor {
  bool is_tensor = true;       // false: the module has an attribute of this name, not a tensor
  std::string dtype;           // "float32", or the tensor's other type (then data is empty)
  std::vector<int64_t> shape;  // {} for a scalar
  std::vector<float> data;     // row-major, the product of shape's values (float32 only)
};

struct ModelTensors {
  std::map<std::string, ModelTensor> attributes;  // the module's own attributes, not recursive
  std::vector<std::string> parameters;            // every parameter's name, recursively
};

}  // namespace sed
