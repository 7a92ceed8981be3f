#pragma once
// Test helper: a small tmpfs mounted over a folder for the length of a test, for the real kernel
// behaviour of a full (ENOSPC) or read-only (EROFS) filesystem under a writer. Needs mount(2) (root
// or a user namespace); without it mounted() is false and error() says why, and the test skips.
// Thread-safety: one object per test.

#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

namespace sed::testing {

class ScratchMount {
 public:
  // options: tmpfs options, e.g. "size=1m".
  ScratchMount(const std::string& dir, const std::string& options) : dir_(dir) {
    std::filesystem::create_directories(dir);
    if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) == 0) {
      mounted_ = true;
    } else {
      error_ = std::strerror(errno);
    }
  }
  ~ScratchMount() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  ScratchMount(const ScratchMount&) = delete;
  ScratchMount& operator=(const ScratchMount&) = delete;

  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }
  bool RemountReadOnly() {
    return ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, nullptr) == 0;
  }
  // Writes a filler file until the filesystem is full.
  void Fill() const {
    std::ofstream filler(dir_ + "/filler", std::ios::binary);
    const std::string chunk(4096, 'x');
    while (filler.write(chunk.data(), static_cast<std::streamsize>(chunk.size())) &&
           filler.flush()) {
    }
  }

 private:
  std::string dir_, error_;
  bool mounted_ = false;
};

inline std::string FileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace sed::testing
