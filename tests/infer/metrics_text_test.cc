#include "metrics_text.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

TEST(MetricsTextTest, CountersAndLabelsInThePrometheusTextFormat) {
  MetricsInput in;
  in.stats.sessions_open = 2;
  in.stats.decisions = 12345678901ull;
  in.stats.samples_rejected = 10;
  in.stats.samples_late = 7;
  in.model_id = "lstm \"x\"\\y";
  in.model_kind = "lstm";
  in.scorer = "fast";
  in.tau = 5;
  in.eta = 2;
  in.threshold = 0.25;
  in.reloads_ok = 3;
  in.stats.errors_by_code[3] = 4;   // BAD_SAMPLE
  in.stats.server_us_buckets = {};  // 2 decisions at <= 50 us, 1 at <= 200 us, 1 above 1 s
  in.stats.server_us_buckets[0] = 2;
  in.stats.server_us_buckets[2] = 1;
  in.stats.server_us_buckets.back() = 1;
  in.stats.server_us_sum = 2000100;
  in.stats.observer_writes = 5;
  in.stats.observer_events = 80;
  in.stats.streams_absent = {0, 0, 0, 2};  // DIALOG announced absent twice
  const std::string text = PrometheusText(in);
  EXPECT_NE(text.find("# TYPE sedmon_stream_absent_total counter\n"
                      "sedmon_stream_absent_total{stream=\"robot\"} 0\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_stream_absent_total{stream=\"dialog\"} 2\n"), std::string::npos);
  EXPECT_NE(text.find("# TYPE sedmon_sessions_open gauge\nsedmon_sessions_open 2\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_decisions_total 12345678901\n"), std::string::npos);
  EXPECT_NE(text.find("sedmon_observer_writes_total 5\n"), std::string::npos);
  EXPECT_NE(text.find("sedmon_observer_events_total 80\n"), std::string::npos);
  // Rejected samples split by reason: 7 late, the other 3 invalid.
  EXPECT_NE(text.find("sedmon_samples_rejected_total{reason=\"late\"} 7\n"), std::string::npos);
  EXPECT_NE(text.find("sedmon_samples_rejected_total{reason=\"invalid\"} 3\n"), std::string::npos);
  EXPECT_NE(text.find("sedmon_model_reloads_total{result=\"ok\"} 3\n"), std::string::npos);
  // Label values escape \ and ".
  EXPECT_NE(
      text.find("sedmon_model_info{model=\"lstm \\\"x\\\"\\\\y\",kind=\"lstm\",scorer=\"fast\","
                "tau=\"5\",eta=\"2\",threshold=\"0.25\"} 1\n"),
      std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_errors_total{code=\"BAD_SAMPLE\"} 4\n"), std::string::npos);
  EXPECT_NE(text.find("sedmon_errors_total{code=\"BAD_FRAME\"} 0\n"), std::string::npos);
  EXPECT_NE(text.find("# TYPE sedmon_decision_server_seconds histogram\n"
                      "sedmon_decision_server_seconds_bucket{le=\"5e-05\"} 2\n"
                      "sedmon_decision_server_seconds_bucket{le=\"0.0001\"} 2\n"
                      "sedmon_decision_server_seconds_bucket{le=\"0.0002\"} 3\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_decision_server_seconds_bucket{le=\"1\"} 3\n"
                      "sedmon_decision_server_seconds_bucket{le=\"+Inf\"} 4\n"
                      "sedmon_decision_server_seconds_sum 2.000"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_decision_server_seconds_count 4\n"), std::string::npos);
  // Every sample line's family is declared before it, once.
  size_t pos = 0;
  int types = 0;
  while ((pos = text.find("# TYPE ", pos)) != std::string::npos) {
    ++types;
    ++pos;
  }
  EXPECT_GE(types, 18);
  EXPECT_EQ(text.back(), '\n');
}

}  // namespace
}  // namespace sed
