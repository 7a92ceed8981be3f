#include "follow_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "sedmon/csv_lexer.h"

namespace sed {

void LineSplitter::Feed(std::string_view bytes, std::vector<Line>* lines) {
  size_t begin = 0;
  for (;;) {
    const size_t nl = bytes.find('\n', begin);
    if (nl == std::string_view::npos) break;
    std::string text = std::move(partial_);
    partial_.clear();
    text.append(bytes.substr(begin, nl - begin));
    text.resize(StripCr(text).size());  // the corpus reader's CRLF rule (sedmon/csv_lexer.h)
    lines->push_back({++lines_, std::move(text)});
    begin = nl + 1;
  }
  partial_.append(bytes.substr(begin));
}

bool LineSplitter::Finish(Line* line) {
  if (partial_.empty()) return false;
  std::string text = std::move(partial_);
  partial_.clear();
  text.resize(StripCr(text).size());
  *line = {++lines_, std::move(text)};
  return true;
}

void LineSplitter::Reset() {
  partial_.clear();
  lines_ = 0;
}

FileFollower::FileFollower(std::string path) : path_(std::move(path)) {
  if (path_ == "-") {
    fd_ = STDIN_FILENO;
    ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK);
  }
}

FileFollower::~FileFollower() { CloseFile(); }

void FileFollower::CloseFile() {
  if (fd_ >= 0 && fd_ != STDIN_FILENO) ::close(fd_);
  if (path_ != "-") fd_ = -1;
}

StatusOr<FileFollower::Poll> FileFollower::Read(std::vector<Line>* lines) {
  Poll poll;
  if (path_ == "-") {
    if (stdin_eof_) {
      poll.eof = true;
      return poll;
    }
  } else {
    struct stat by_path;
    if (::stat(path_.c_str(), &by_path) != 0) {
      if (errno == ENOENT) return poll;  // not yet there, or being replaced: wait
      return Status::IoError("cannot stat '" + path_ + "': " + std::strerror(errno));
    }
    const bool replaced = fd_ >= 0 && (by_path.st_dev != dev_ || by_path.st_ino != ino_);
    bool shrank = false;
    if (fd_ >= 0 && !replaced) {
      struct stat by_fd;
      if (::fstat(fd_, &by_fd) != 0) {
        return Status::IoError("cannot stat '" + path_ + "': " + std::strerror(errno));
      }
      shrank = by_fd.st_size < offset_;
    }
    if (replaced || shrank) {
      CloseFile();
      splitter_.Reset();
      offset_ = 0;
      poll.restarted = true;
    }
    if (fd_ < 0) {
      fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
      if (fd_ < 0) {
        if (errno == ENOENT) return poll;
        return Status::IoError("cannot open '" + path_ + "': " + std::strerror(errno));
      }
      struct stat st;
      if (::fstat(fd_, &st) != 0) {
        const Status s = Status::IoError("cannot stat '" + path_ + "': " + std::strerror(errno));
        CloseFile();
        return s;
      }
      dev_ = st.st_dev;
      ino_ = st.st_ino;
    }
  }
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd_, buf, sizeof buf);
    if (n > 0) {
      offset_ += n;
      poll.grew = true;
      splitter_.Feed(std::string_view(buf, static_cast<size_t>(n)), lines);
      continue;
    }
    if (n == 0) {
      if (path_ == "-") stdin_eof_ = poll.eof = true;
      break;
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) break;
    return Status::IoError("cannot read '" + path_ + "': " + std::strerror(errno));
  }
  return poll;
}

}  // namespace sed
