#include "stream_merger.h"

#include <algorithm>

namespace sed {

StreamMerger::StreamMerger(int num_streams, double lateness_s, size_t max_queued)
    : streams_(static_cast<size_t>(num_streams)), lateness_(lateness_s), max_queued_(max_queued) {}

void StreamMerger::Advance(int stream, double t) {
  State& s = streams_[stream];
  s.read = std::max(s.read, t);
}

void StreamMerger::Push(int stream, v1::Sample sample) {
  streams_[stream].queue.push_back(std::move(sample));
  ++queued_;
}

void StreamMerger::SetWaited(int stream, bool waited) { streams_[stream].waited = waited; }

void StreamMerger::Restart(int stream) {
  streams_[stream].read = -std::numeric_limits<double>::infinity();
}

int StreamMerger::Earliest() const {
  int best = -1;
  for (int i = 0; i < static_cast<int>(streams_.size()); ++i) {
    const auto& q = streams_[i].queue;
    if (q.empty()) continue;
    if (best < 0 || q.front().t() < streams_[best].queue.front().t()) best = i;
  }
  return best;
}

void StreamMerger::PopTo(int stream, std::vector<v1::Sample>* out) {
  out->push_back(std::move(streams_[stream].queue.front()));
  streams_[stream].queue.pop_front();
  --queued_;
}

void StreamMerger::Release(std::vector<v1::Sample>* out) {
  double frontier = std::numeric_limits<double>::infinity();
  for (const State& s : streams_) {
    if (s.waited) frontier = std::min(frontier, s.read + lateness_);
  }
  for (int i; (i = Earliest()) >= 0;) {
    if (streams_[i].queue.front().t() < frontier) {
      PopTo(i, out);
    } else if (queued_ > max_queued_) {
      PopTo(i, out);
      ++forced_;
    } else {
      break;
    }
  }
}

void StreamMerger::ReleaseAll(std::vector<v1::Sample>* out) {
  for (int i; (i = Earliest()) >= 0;) PopTo(i, out);
}

}  // namespace sed
