#include "sedmon/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace sed {
namespace {

std::string FolderOf(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Removes tmp_path and returns an I/O error naming `what` and the OS's reason (errno as it was).
Status Fail(const std::string& tmp_path, const std::string& what) {
  const std::string err = std::strerror(errno);
  ::unlink(tmp_path.c_str());
  return Status::IoError(what + ": " + err);
}

}  // namespace

std::string TempPathFor(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

Status CheckOutputPath(const std::string& path) {
  if (path.empty()) return Status::InvalidArgument("empty output path");
  const size_t slash = path.find_last_of('/');
  const std::string folder = slash == std::string::npos ? "."
                             : slash == 0               ? "/"
                                                        : path.substr(0, slash);
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return Status::IoError("cannot write " + path + ": it is a folder (expected a file name)");
  }
  if (::stat(folder.c_str(), &st) != 0) {
    return Status::IoError("cannot write " + path + ": its folder " + folder + " does not exist (" +
                           std::strerror(errno) + ")");
  }
  if (!S_ISDIR(st.st_mode)) {
    return Status::IoError("cannot write " + path + ": " + folder + " is not a folder");
  }
  if (::access(folder.c_str(), W_OK) != 0) {
    return Status::IoError("cannot write " + path + ": its folder " + folder +
                           " is not writable (" + std::strerror(errno) + ")");
  }
  return Status::Ok();
}

Status CheckOutputFolder(const std::string& path) {
  if (path.empty()) return Status::InvalidArgument("empty output folder");
  std::string existing = path;
  struct stat st;
  while (::stat(existing.c_str(), &st) != 0) {
    if (errno != ENOENT && errno != ENOTDIR) {  // ENOTDIR: a part is a file, named below
      return Status::IoError("cannot create folder " + path + ": " + existing + ": " +
                             std::strerror(errno));
    }
    while (existing.size() > 1 && existing.back() == '/') existing.pop_back();
    const size_t slash = existing.find_last_of('/');
    existing = slash == std::string::npos ? "." : slash == 0 ? "/" : existing.substr(0, slash);
  }
  if (!S_ISDIR(st.st_mode)) {
    return Status::IoError("cannot create folder " + path + ": " + existing + " is not a folder");
  }
  if (::access(existing.c_str(), W_OK) != 0) {
    return Status::IoError((existing == path ? "cannot write into folder " + path
                                             : "cannot create folder " + path + ": " + existing) +
                           " is not writable (" + std::strerror(errno) + ")");
  }
  return Status::Ok();
}

Status CommitFile(const std::string& tmp_path, const std::string& path) {
  // fsync through a new descriptor flushes the file's data whoever wrote it.
  const int fd = ::open(tmp_path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Fail(tmp_path, "writing " + path + ": cannot reopen " + tmp_path);
  if (::fsync(fd) != 0) {
    Status s = Fail(tmp_path, "writing " + path + ": fsync");
    ::close(fd);
    return s;
  }
  ::close(fd);
  if (::rename(tmp_path.c_str(), path.c_str()) != 0) {
    return Fail(tmp_path, "renaming " + tmp_path + " to " + path);
  }
  // The new file is in place from here on: the folder's flush makes the rename durable, and a
  // folder that cannot be flushed (a filesystem without directory fsync) cannot undo it, so its
  // failure is not reported as a failed write.
  const int dfd = ::open(FolderOf(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write) {
  const std::string tmp = TempPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return Status::IoError("cannot create " + tmp + " (for " + path +
                             "): " + std::strerror(errno));
    }
    write(out);
    out.flush();
    if (out) out.close();
    if (!out) {
      const std::string err = std::strerror(errno);
      std::remove(tmp.c_str());
      return Status::IoError("writing " + path + " failed (" + err +
                             "); the previous file is intact");
    }
  }
  return CommitFile(tmp, path);
}

Status WriteFileAtomically(const std::string& path, std::string_view bytes) {
  const std::string tmp = TempPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) {
    return Status::IoError("cannot create " + tmp + " (for " + path + "): " + std::strerror(errno));
  }
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) {
      Status s = Fail(tmp, "writing " + path + " failed; the previous file is intact");
      ::close(fd);
      return s;
    }
    done += static_cast<size_t>(w);
  }
  // close() reports a deferred write error (NFS, quotas): a file that did not close is not
  // committed.
  if (::close(fd) != 0)
    return Fail(tmp, "writing " + path + " failed at close; the previous file is intact");
  return CommitFile(tmp, path);
}

}  // namespace sed
