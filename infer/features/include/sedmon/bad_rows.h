#pragma once
// The one rule for a row of a tool's CSV that cannot be read, shared by sed_stream (tools/live:
// dropped, counted and logged; fatal under --strict) and `train_sed predict --skip-bad-rows`
// (train/corpus/stream_csv.cc), so that offline reproduces an online run row for row:
//   - a row is bad when its field count is not the header's, when a field the reader uses is not
//     what its column needs (a finite number that fits a float; OpenFace's success and face_id
//     numbers), or when its time is before the previous good row's (CheckRowTime);
//   - a bad row is dropped whole: no sample, and its time is not the file's position, so the next
//     row is checked against the last good one;
//   - under BadRowPolicy::kFail it is an error naming "<file>:<line>: <what>" instead.
// The readers decide what a field needs (sedmon/csv_lexer.h's rules); this file decides what a bad
// row does. Thread-safety: BadRows is a value, one per file being read.

#include <cstdint>
#include <string>
#include <string_view>

#include "sedmon/status.h"

namespace sed {

enum class BadRowPolicy : uint8_t { kFail, kSkip };

// Ok when t is at or after previous; else the error text readers give for a time going backwards:
// "column 'C': timestamp T is before the previous row's P: timestamps must not decrease".
Status CheckRowTime(const std::string& column, double t, double previous);

// The largest value of a raw feature whose values are integers 0..max (engagement_zone 3,
// looking_at_robot 1), or -1 for the others (REQUIRES: 0 <= feature < 48). A row with another value
// there is bad to both readers.
int RawIntegerMax(int feature);
// Ok when v is an integer 0..max; else "column 'C': expected an integer 0..M, found 'TEXT'".
Status CheckIntegerField(const std::string& column, std::string_view text, double v, int max);

// The bad rows of one file.
class BadRows {
 public:
  explicit BadRows(BadRowPolicy policy = BadRowPolicy::kFail) : policy_(policy) {}

  // A bad row; `where` is "<file>:<line>: <what>". kFail: the InvalidArgument naming it, nothing
  // counted. kSkip: counted (the first and last kept) and Ok: the caller drops the row.
  Status Add(std::string where);

  BadRowPolicy policy() const { return policy_; }
  int64_t count() const { return count_; }
  const std::string& first() const { return first_; }  // empty while count() == 0
  const std::string& last() const { return last_; }

 private:
  BadRowPolicy policy_;
  int64_t count_ = 0;
  std::string first_, last_;
};

}  // namespace sed
