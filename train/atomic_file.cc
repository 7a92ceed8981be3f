#include "train/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace sed {

std::string TempPathFor(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

Status CommitFile(const std::string& tmp_path, const std::string& path) {
  int fd = ::open(tmp_path.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const std::string err = std::strerror(errno);
    if (fd >= 0) ::close(fd);
    std::remove(tmp_path.c_str());
    return Status::IoError("writing " + path + ": " + err);
  }
  ::close(fd);
  if (std::rename(tmp_path.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    std::remove(tmp_path.c_str());
    return Status::IoError("renaming " + tmp_path + " to " + path + ": " + err);
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write) {
  const std::string tmp = TempPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return Status::IoError("cannot create " + tmp + " (for " + path + "): " + std::strerror(errno));
    }
    write(out);
    out.flush();
    if (!out) {
      const std::string err = std::strerror(errno);
      out.close();
      std::remove(tmp.c_str());
      return Status::IoError("writing " + path + " failed (" + err + "); the previous file is intact");
    }
  }
  return CommitFile(tmp, path);
}

}  // namespace sed
