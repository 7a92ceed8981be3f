#pragma once
// Following a text file that another process (OpenFace, openSMILE, a robot logger) is still
// writing: LineSplitter turns bytes into complete lines and holds back a partial last line until
// its newline arrives (pure, no I/O); FileFollower polls one path (or stdin, "-"), waits for a file
// that does not exist yet, and reports a restart when the file shrinks or is replaced (another
// inode), so the caller can begin again from its first line. Polling, not inotify: portable, and
// 20-50 ms is far below a 500 ms block. Thread-safety: none; one thread per object.
#include <sys/types.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sedmon/status.h"

namespace sed {

struct Line {
  int64_t number;    // 1-based line number in the file (for "file:line" in errors)
  std::string text;  // without the '\n' and without a '\r' before it
};

class LineSplitter {
 public:
  // Appends the complete lines of `bytes` (after what Feed was given before) to *lines.
  void Feed(std::string_view bytes, std::vector<Line>* lines);
  // The partial last line, as a line, when the writer is known to be done (end of input); empty
  // when there is none. The splitter is then empty.
  bool Finish(Line* line);
  bool has_partial() const { return !partial_.empty(); }
  void Reset();

 private:
  std::string partial_;
  int64_t lines_ = 0;
};

class FileFollower {
 public:
  // "-" follows stdin (no restart detection: a pipe cannot be rewritten).
  explicit FileFollower(std::string path);
  ~FileFollower();
  FileFollower(const FileFollower&) = delete;
  FileFollower& operator=(const FileFollower&) = delete;

  struct Poll {
    bool restarted = false;  // the file shrank or was replaced: *lines are from its beginning
    bool grew = false;       // bytes were read
    bool eof = false;        // stdin only: the writer closed it
  };
  // Reads what was appended since the last call and appends the complete lines to *lines. A file
  // that does not exist (yet) is not an error: nothing is read. A restart is detected before
  // reading: the size below what was read, or the path naming another inode; the new file is then
  // read from its first byte. REQUIRES: *lines empty or the caller's own.
  StatusOr<Poll> Read(std::vector<Line>* lines);
  // The held-back partial last line (see LineSplitter::Finish), for a writer known to be done.
  bool Finish(Line* line) { return splitter_.Finish(line); }
  bool exists() const { return fd_ >= 0; }
  const std::string& path() const { return path_; }

 private:
  void CloseFile();

  std::string path_;
  int fd_ = -1;
  dev_t dev_ = 0;
  ino_t ino_ = 0;
  int64_t offset_ = 0;
  bool stdin_eof_ = false;
  LineSplitter splitter_;
};

}  // namespace sed
