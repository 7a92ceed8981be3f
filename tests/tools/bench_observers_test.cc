// sed_bench's reader of the daemon's /metrics text (tools/bench/bench_observers.h): the samples the
// parts' verdicts read, on the daemon's own output (PrometheusText's shape) and on lines that are
// not samples.
#include "bench_observers.h"

#include <gtest/gtest.h>

#include <string>

namespace sed::bench {
namespace {

TEST(ParseMetricsTextTest, ReadsUnlabelledAndLabelledSamplesAndSkipsComments) {
  const std::string text =
      "# HELP sedmon_decisions_total Decisions sent.\n"
      "# TYPE sedmon_decisions_total counter\n"
      "sedmon_decisions_total 1150000\n"
      "sedmon_errors_total{code=\"BAD_FRAME\"} 2\n"
      "sedmon_decision_server_seconds_sum 0.125\n"
      "sedmon_observers_dropped_total 1\n";
  const auto m = ParseMetricsText(text);
  EXPECT_EQ(m.size(), 4u);
  EXPECT_EQ(m.at("sedmon_decisions_total"), 1150000);
  EXPECT_EQ(m.at("sedmon_errors_total{code=\"BAD_FRAME\"}"), 2);
  EXPECT_DOUBLE_EQ(m.at("sedmon_decision_server_seconds_sum"), 0.125);
  EXPECT_EQ(m.at("sedmon_observers_dropped_total"), 1);
}

TEST(ParseMetricsTextTest, LinesThatAreNotSamplesAreSkipped) {
  const auto m = ParseMetricsText(
      "\n"
      "no_value\n"
      " 3\n"
      "sedmon_x 12abc\n"
      "sedmon_y \n"
      "sedmon_z 7");  // the last line without its newline still counts
  EXPECT_EQ(m.size(), 1u);
  EXPECT_EQ(m.at("sedmon_z"), 7);
}

TEST(MetricTest, AnAbsentSampleIsAnErrorNamingIt) {
  const auto m = ParseMetricsText("sedmon_a 1\n");
  ASSERT_TRUE(Metric(m, "sedmon_a").ok());
  EXPECT_EQ(*Metric(m, "sedmon_a"), 1);
  const auto missing = Metric(m, "sedmon_observers_dropped_total");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("sedmon_observers_dropped_total"), std::string::npos);
}

}  // namespace
}  // namespace sed::bench
