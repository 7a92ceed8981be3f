#include "infer/model_file.h"

#include <cerrno>
#include <cstring>
#include <fstream>

namespace sed {
namespace {

std::string OsError(const std::string& what, const std::string& path) {
  return what + " " + path + ": " + std::strerror(errno);
}

}  // namespace

StatusOr<LoadedModel> LoadTorchScript(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) {
      return errno == ENOENT ? Status::NotFound(OsError("cannot open model", path))
                             : Status::IoError(OsError("cannot open model", path));
    }
  }
  LoadedModel loaded;
  torch::jit::ExtraFilesMap extra{{kMetadataFile, ""}};
  try {
    loaded.module = torch::jit::load(path, torch::kCPU, extra);
  } catch (const c10::Error& e) {
    return Status::InvalidArgument(
        path + ": not a readable TorchScript file: " + e.what_without_backtrace());
  } catch (const std::exception& e) {
    return Status::InvalidArgument(path + ": not a readable TorchScript file: " + e.what());
  }
  const std::string& text = extra[kMetadataFile];
  if (text.empty()) {
    return Status::InvalidArgument(path + ": no extra file " + kMetadataFile +
                                   " (not a sedmon model)");
  }
  loaded.metadata = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (loaded.metadata.is_discarded() || !loaded.metadata.is_object()) {
    return Status::InvalidArgument(path + ": " + kMetadataFile + " is not a JSON object");
  }
  if (loaded.metadata.value("param_naming", "") != kParamNaming) {
    return Status::InvalidArgument(path + ": " + kMetadataFile + " param_naming is not " +
                                   kParamNaming);
  }
  loaded.module.eval();
  return loaded;
}

StatusOr<torch::Tensor> RunTorchScript(LoadedModel& model, const torch::Tensor& raw_windows) {
  try {
    torch::NoGradGuard no_grad;
    auto out = model.module.forward({raw_windows}).toTensor();
    if (out.dim() != 1 || out.size(0) != raw_windows.size(0)) {
      return Status::Internal("TorchScript model returned shape " + c10::str(out.sizes()));
    }
    return out;
  } catch (const c10::Error& e) {
    return Status::InvalidArgument(std::string("running the TorchScript model: ") +
                                   e.what_without_backtrace());
  } catch (const std::exception& e) {
    return Status::InvalidArgument(std::string("running the TorchScript model: ") + e.what());
  }
}

}  // namespace sed
