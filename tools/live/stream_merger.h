#pragma once
// The merge rule of sed_stream (docs/daemon.md, "Live: sed_stream"): samples of several streams,
// each in its own time order, leave in time order across streams as far as what has been read
// allows, and a faster stream is held back so that nothing leaves more than the session's lateness
// L ahead of the slowest stream still waited for. Precisely: a queued sample at t is released
// when it is the earliest queued one and t < min over waited streams of (read_s + L), where read_s
// is the time of stream s's last row read (rows without a sample count: OpenFace's no-face rows
// still say how far the file has gone). A later sample of s is at or after read_s, so its block
// ends after read_s and closes at the earliest with a sample at or after read_s + L: what was
// released cannot close it, and the daemon's blocks are those of the whole files merged offline.
// A waited stream with no row yet holds everything back; the caller stops waiting for a stream
// that stalls or has ended (SetWaited). Pure: no clock, no I/O. Thread-safety: none.
#include <cstdint>
#include <deque>
#include <limits>
#include <vector>

#include "sedmon/sed.pb.h"

namespace sed {

// More queued samples than this (about 5 minutes of all four streams at their usual ~150 per
// second) are released regardless of the rule, oldest first, and counted: a stream that never
// starts must not hold the others in memory for ever.
constexpr size_t kMaxQueuedSamples = 50000;

class StreamMerger {
 public:
  // REQUIRES: lateness_s >= 0; streams are 0 .. num_streams - 1, all waited for at first.
  StreamMerger(int num_streams, double lateness_s, size_t max_queued = kMaxQueuedSamples);

  // A row of `stream` at time t was read (REQUIRES: t not before the stream's previous row).
  void Advance(int stream, double t);
  // A sample of `stream` (its row was Advance'd): queued until the rule releases it.
  void Push(int stream, v1::Sample sample);
  void SetWaited(int stream, bool waited);
  bool waited(int stream) const { return streams_[stream].waited; }
  // The stream's file began again: what it reads next is a new file (queued samples stay).
  void Restart(int stream);
  // Appends the released samples to *out, in time order (ties: lower stream first).
  void Release(std::vector<v1::Sample>* out);
  // Appends every queued sample, in time order (the end of the files).
  void ReleaseAll(std::vector<v1::Sample>* out);
  void set_lateness(double lateness_s) { lateness_ = lateness_s; }

  size_t queued() const { return queued_; }
  // Samples released over the queue bound, against the rule, since construction.
  int64_t forced() const { return forced_; }
  // The time of the last row read of `stream`; -inf before its first.
  double read_up_to(int stream) const { return streams_[stream].read; }

 private:
  struct State {
    std::deque<v1::Sample> queue;
    double read = -std::numeric_limits<double>::infinity();
    bool waited = true;
  };
  // The stream whose front sample is earliest, or -1 when every queue is empty.
  int Earliest() const;
  void PopTo(int stream, std::vector<v1::Sample>* out);

  std::vector<State> streams_;
  double lateness_;
  size_t max_queued_;
  size_t queued_ = 0;
  int64_t forced_ = 0;
};

}  // namespace sed
