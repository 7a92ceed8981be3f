#pragma once
// The one way sedmon replaces a file (results, exported models, corpus files), so that neither a
// reader, nor a crash, nor a power cut sees half of it: the bytes go to a temporary file in the
// same folder ("<path>.tmp.<pid>"), which is flushed to disk (fsync) and renamed over `path`; then
// the folder is flushed, so that the rename itself survives a power cut. On any error before the
// rename the previous file at `path` is left as it was and the temporary file is removed.
// Thread-safety: distinct paths may be written concurrently.

#include <functional>
#include <ostream>
#include <string>
#include <string_view>

#include "sedmon/status.h"

namespace sed {

// Calls write(stream) and commits the result to `path`. A failed stream (disk full) is an error.
Status WriteFileAtomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write);

// Commits `bytes` to `path` (a buffer already serialised, e.g. a TorchScript archive).
Status WriteFileAtomically(const std::string& path, std::string_view bytes);

// Commits a file already written and closed at tmp_path (by code that writes files itself, through
// a buffer or a library) to `path`: fsync, rename, fsync of the folder. Removes tmp_path on error.
// REQUIRES: tmp_path is in the same folder as `path` (TempPathFor), or the rename is not atomic.
Status CommitFile(const std::string& tmp_path, const std::string& path);

// A temporary name next to `path` for CommitFile: same folder, so same filesystem.
std::string TempPathFor(const std::string& path);

// Whether `path` can be written by WriteFileAtomically: it is not a folder, and its folder exists,
// is a folder and is writable. A command calls it before any work, so that an hour's result is not
// lost to a typo in
// --out; the error names the folder and the reason.
Status CheckOutputPath(const std::string& path);

// The same for a folder a command creates (create_directories) and writes files into: it is a
// writable folder, or the nearest part of it that exists is a writable folder (so that creating
// the rest can succeed). The error names the path, the part that is wrong and the reason.
Status CheckOutputFolder(const std::string& path);

}  // namespace sed
