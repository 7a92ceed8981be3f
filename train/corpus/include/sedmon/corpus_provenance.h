#pragma once
// What a corpus folder says it is, for reports and the captions of their pictures:
// <corpus>/corpus.json is written by whatever generated the corpus (`train_sed corpus synth` writes
// {"synthetic": true, "generator": ..., its options}); a recorded corpus has none, or one with
// "synthetic": false. Thread-safety: pure functions over the file system.

#include <nlohmann/json.hpp>
#include <string>

#include "sedmon/status.h"

namespace sed {

inline constexpr const char* kCorpusProvenanceFile = "corpus.json";

// Writes <dir>/corpus.json atomically. REQUIRES: provenance is an object with a boolean
// "synthetic".
Status WriteCorpusProvenance(const std::string& dir, const nlohmann::json& provenance);

// {"name": the folder's name, "path": dir, "synthetic": true | false | null (null: nothing says),
//  and the file's other fields}. A corpus.json that is not a JSON object, or whose "synthetic" is
// not a boolean, is an error naming the file and the field.
StatusOr<nlohmann::json> ReadCorpusProvenance(const std::string& dir);

}  // namespace sed
