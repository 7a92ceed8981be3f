#include "live_page.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace sed {
namespace {

// The page counts from the events' totals, not from what it was sent: each event's JSON has them,
// and a catch-up's started event (of a running or an ended session) has its last decision.
TEST(LivePageTest, EventJsonCarriesTheSessionsTotals) {
  v1::SessionEvent e;
  e.set_kind(v1::SessionEvent::STARTED);
  e.set_connection(7);
  e.set_robot_id("pepper-hall");
  e.set_unix_time(1000.5);
  e.set_catch_up(true);
  e.mutable_totals()->set_decisions(1058);
  e.mutable_totals()->set_sed_decisions(61);
  e.mutable_totals()->set_started_unix_time(1000.5);
  e.mutable_totals()->mutable_last_decision()->set_t(529.5);
  e.mutable_totals()->mutable_last_decision()->set_p_sed(0.75f);
  e.mutable_totals()->mutable_last_decision()->set_label(1);
  const nlohmann::json j = nlohmann::json::parse(SessionEventJson(e));
  EXPECT_EQ(j["kind"], "started");
  EXPECT_EQ(j["decisions"], 1058);
  EXPECT_EQ(j["sed"], 61);
  EXPECT_EQ(j["catch_up"], true);
  EXPECT_EQ(j["started"], 1000.5);
  EXPECT_EQ(j["last"]["t"], 529.5);
  EXPECT_EQ(j["last"]["p"], 0.75);
  EXPECT_EQ(j["last"]["label"], 1);

  v1::SessionEvent d;
  d.set_kind(v1::SessionEvent::DECISION);
  d.mutable_decision()->set_t(3);
  d.mutable_totals()->set_decisions(5);
  const nlohmann::json k = nlohmann::json::parse(SessionEventJson(d));
  EXPECT_EQ(k["decisions"], 5);
  EXPECT_EQ(k["catch_up"], false);
  EXPECT_FALSE(k.contains("started"));
  EXPECT_FALSE(k.contains("last"));
}

// The page says "no sessions yet" and is "live" only with a session open: the page's own script
// decides, the browser test (tests/python/live_page_test.py) checks it; here, that it has them.
TEST(LivePageTest, PageHasItsEmptyAndEndedStates) {
  const std::string& page = LivePageHtml();
  EXPECT_NE(page.find("no sessions yet"), std::string::npos);
  EXPECT_NE(page.find("ended-rows"), std::string::npos);
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);  // no external assets
}

}  // namespace
}  // namespace sed
