#include "sedmon/token_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "sedmon/limits.h"

namespace sed {
namespace {

bool Fail(const std::string& path, const std::string& what, std::string* error) {
  *error = "token file " + path + ": " + what;
  return false;
}

}  // namespace

bool ReadTokenFile(const std::string& path, std::string* token, std::string* error) {
  // fstat on the descriptor that is read: the file checked is the file used.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Fail(path, std::strerror(errno), error);
  struct stat st;
  std::string text;
  std::string problem;
  if (::fstat(fd, &st) != 0) {
    problem = std::strerror(errno);
  } else if (!S_ISREG(st.st_mode)) {
    problem = "not a regular file";
  } else if (st.st_mode & (S_IRWXG | S_IRWXO)) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    problem = std::string("accessible by group or others (mode ") + mode + "): chmod 600 " + path;
  } else if (static_cast<size_t>(st.st_size) > kMaxAuthTokenBytes) {
    problem = std::to_string(st.st_size) + " bytes, more than the " +
              std::to_string(kMaxAuthTokenBytes) + " a token may have";
  } else {
    text.resize(kMaxAuthTokenBytes + 1);
    size_t got = 0;
    while (got < text.size()) {
      const ssize_t n = ::read(fd, &text[got], text.size() - got);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        problem = std::strerror(errno);
        break;
      }
      if (n == 0) break;
      got += static_cast<size_t>(n);
    }
    text.resize(got);
    if (problem.empty() && got > kMaxAuthTokenBytes) problem = "grew while being read";
  }
  ::close(fd);
  if (!problem.empty()) return Fail(path, problem, error);
  if (!text.empty() && text.back() == '\n') text.pop_back();
  if (!text.empty() && text.back() == '\r') text.pop_back();
  if (text.empty()) return Fail(path, "empty (expected one line: the token)", error);
  if (text.find('\n') != std::string::npos) {
    return Fail(path, "more than one line (expected one line: the token)", error);
  }
  *token = std::move(text);
  return true;
}

bool SameToken(const std::string& presented, const std::string& expected) {
  unsigned char diff = presented.size() == expected.size() ? 0 : 1;
  const size_t n = std::min(presented.size(), expected.size());
  for (size_t i = 0; i < n; ++i) diff |= static_cast<unsigned char>(presented[i] ^ expected[i]);
  return diff == 0;
}

}  // namespace sed
