#include "stream_merger.h"

#include <gtest/gtest.h>

#include <vector>

namespace sed {
namespace {

v1::Sample At(double t, v1::Stream stream = v1::STREAM_ROBOT) {
  v1::Sample s;
  s.set_t(t);
  s.set_stream(stream);
  return s;
}

std::vector<double> Times(const std::vector<v1::Sample>& v) {
  std::vector<double> out;
  for (const auto& s : v) out.push_back(s.t());
  return out;
}

void Row(StreamMerger* m, int stream, double t, bool sample = true) {
  m->Advance(stream, t);
  if (sample) m->Push(stream, At(t));
}

TEST(StreamMergerTest, AWaitedStreamWithNoRowHoldsEverything) {
  StreamMerger m(2, 0.5);
  Row(&m, 0, 0.0);
  Row(&m, 0, 1.0);
  std::vector<v1::Sample> out;
  m.Release(&out);
  EXPECT_TRUE(out.empty());
  m.SetWaited(1, false);  // stalled, or ended
  m.Release(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{0.0, 1.0}));
}

TEST(StreamMergerTest, FasterStreamIsHeldToLessThanLatenessAheadOfTheSlowest) {
  StreamMerger m(2, 0.5);
  for (double t : {0.0, 0.2, 0.4, 0.6, 0.8, 1.0}) Row(&m, 0, t);
  Row(&m, 1, 0.1);
  std::vector<v1::Sample> out;
  m.Release(&out);
  // Stream 1 has been read up to 0.1: everything before 0.6 leaves, in time order.
  EXPECT_EQ(Times(out), (std::vector<double>{0.0, 0.1, 0.2, 0.4}));
  Row(&m, 1, 0.3, /*sample=*/false);  // a row without a sample still moves the stream on
  out.clear();
  m.Release(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{0.6}));
  out.clear();
  m.ReleaseAll(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{0.8, 1.0}));
}

TEST(StreamMergerTest, ZeroLatenessReleasesOnlyWhatIsStrictlyBeforeEveryStream) {
  StreamMerger m(2, 0.0);
  Row(&m, 0, 1.0);
  Row(&m, 1, 0.5);
  std::vector<v1::Sample> out;
  m.Release(&out);
  EXPECT_TRUE(out.empty());  // stream 1's next row may still be at 0.5
  Row(&m, 1, 0.7, /*sample=*/false);
  m.Release(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{0.5}));
  Row(&m, 1, 1.5);
  Row(&m, 0, 1.2, /*sample=*/false);
  out.clear();
  m.Release(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{1.0}));
  out.clear();
  m.ReleaseAll(&out);
  EXPECT_EQ(Times(out), (std::vector<double>{1.5}));
}

TEST(StreamMergerTest, QueueBoundIsCrossedOldestFirstAndCounted) {
  StreamMerger m(2, 0.5, /*max_queued=*/3);
  for (double t : {0.0, 1.0, 2.0, 3.0}) Row(&m, 0, t);
  std::vector<v1::Sample> out;
  m.Release(&out);  // stream 1 never started: only the bound lets anything go
  EXPECT_EQ(Times(out), (std::vector<double>{0.0}));
  EXPECT_EQ(m.forced(), 1);
  EXPECT_EQ(m.queued(), 3u);
}

TEST(StreamMergerTest, RestartWaitsForTheStreamsNewFirstRow) {
  StreamMerger m(2, 0.5);
  Row(&m, 0, 5.0);
  Row(&m, 1, 5.0);
  std::vector<v1::Sample> out;
  m.Release(&out);
  EXPECT_EQ(out.size(), 2u);
  m.Restart(1);
  Row(&m, 0, 5.2);
  out.clear();
  m.Release(&out);
  EXPECT_TRUE(out.empty());
}

}  // namespace
}  // namespace sed
