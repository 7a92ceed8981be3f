#include "sedmon/model_file.h"

#include <cerrno>
#include <cstring>
#include <fstream>

namespace sed {
namespace {

std::string OsError(const std::string& what, const std::string& path) {
  return what + " " + path + ": " + std::strerror(errno);
}

}  // namespace

StatusOr<ModelFile> LoadModelFile(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) {
      return errno == ENOENT ? Status::NotFound(OsError("cannot open model", path))
                             : Status::IoError(OsError("cannot open model", path));
    }
  }
  ModelFile file;
  file.path = path;
  torch::jit::ExtraFilesMap extra{{kMetadataFile, ""}};
  try {
    file.module = torch::jit::load(path, torch::kCPU, extra);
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
  const nlohmann::json metadata = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (metadata.is_discarded()) {
    return Status::InvalidArgument(path + ": " + kMetadataFile + " is not a JSON object");
  }
  SED_ASSIGN_OR_RETURN(file.info, ModelInfo::FromJson(metadata, path));
  file.module.eval();
  return file;
}

StatusOr<torch::Tensor> RunTorchScript(torch::jit::Module& module,
                                       const torch::Tensor& raw_windows) {
  try {
    torch::NoGradGuard no_grad;
    auto out = module.forward({raw_windows}).toTensor();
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
