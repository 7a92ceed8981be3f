#pragma once
// Writing a result file so that a reader never sees half of it: the bytes go to "<path>.tmp.<pid>"
// in the same folder, are flushed to disk, and the temporary file is renamed over `path`. On any
// error the previous file at `path` is left as it was and the temporary file is removed.
// Thread-safety: distinct paths may be written concurrently.

#include <functional>
#include <ostream>
#include <string>

#include "infer/status.h"

namespace sed {

// Calls write(stream) and commits the result to `path`. A failed stream (disk full) is an error.
Status WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

// Commits a file already written at tmp_path (by a library that writes files itself) to `path`:
// fsync, then rename. Removes tmp_path on error.
Status CommitFile(const std::string& tmp_path, const std::string& path);

// A temporary name next to `path` for CommitFile.
std::string TempPathFor(const std::string& path);

}  // namespace sed
