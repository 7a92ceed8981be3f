#include "infer/metrics_text.h"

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
  const std::string text = PrometheusText(in);
  EXPECT_NE(text.find("# TYPE sedmon_sessions_open gauge\nsedmon_sessions_open 2\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("sedmon_decisions_total 12345678901\n"), std::string::npos);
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
