#include "sedmon/corpus_provenance.h"

#include <filesystem>

#include "sedmon/atomic_file.h"
#include "sedmon/stream_csv.h"

namespace sed {
namespace fs = std::filesystem;

Status WriteCorpusProvenance(const std::string& dir, const nlohmann::json& provenance) {
  if (!provenance.is_object() || !provenance.contains("synthetic") ||
      !provenance["synthetic"].is_boolean())
    return Status::InvalidArgument(
        "corpus provenance: expected an object with a boolean synthetic");
  return WriteFileAtomically((fs::path(dir) / kCorpusProvenanceFile).string(),
                             [&](std::ostream& out) { out << provenance.dump(1) << "\n"; });
}

StatusOr<nlohmann::json> ReadCorpusProvenance(const std::string& dir) {
  const fs::path folder = fs::path(dir).lexically_normal();
  std::string name = folder.filename().string();
  if (name.empty()) name = folder.parent_path().filename().string();  // "corpus/" -> "corpus"
  nlohmann::json out = {{"name", name}, {"path", dir}, {"synthetic", nullptr}};
  const std::string path = (fs::path(dir) / kCorpusProvenanceFile).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return out;
  SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(path));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object())
    return Status::InvalidArgument(path + ": not a JSON object");
  if (j.contains("synthetic") && !j["synthetic"].is_boolean())
    return Status::InvalidArgument(path + ": synthetic: expected true or false");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "name" && it.key() != "path") out[it.key()] = it.value();
  return out;
}

}  // namespace sed
