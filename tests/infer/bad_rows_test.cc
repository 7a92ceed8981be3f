#include "sedmon/bad_rows.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

TEST(BadRowsTest, FailNamesTheRowAndCountsNothing) {
  BadRows bad(BadRowPolicy::kFail);
  Status s = bad.Add("robot.csv:7: column 'sonar_front' (field 2): expected a number, found 'x'");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(),
            "robot.csv:7: column 'sonar_front' (field 2): expected a number, found 'x'");
  EXPECT_EQ(bad.count(), 0);
  EXPECT_TRUE(bad.first().empty());
}

TEST(BadRowsTest, SkipCountsAndKeepsTheFirstAndTheLast) {
  BadRows bad(BadRowPolicy::kSkip);
  EXPECT_TRUE(bad.Add("f.csv:3: a").ok());
  EXPECT_TRUE(bad.Add("f.csv:9: b").ok());
  EXPECT_TRUE(bad.Add("f.csv:12: c").ok());
  EXPECT_EQ(bad.count(), 3);
  EXPECT_EQ(bad.first(), "f.csv:3: a");
  EXPECT_EQ(bad.last(), "f.csv:12: c");
}

TEST(BadRowsTest, ATimeEqualToThePreviousIsInOrderAnEarlierOneIsNot) {
  EXPECT_TRUE(CheckRowTime("timestamp", 1.5, 1.5).ok());
  EXPECT_TRUE(CheckRowTime("timestamp", 0.0, -1e300).ok());
  Status s = CheckRowTime("frameTime", 0.4, 0.5);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(),
            "column 'frameTime': timestamp 0.400000 is before the previous row's 0.500000: "
            "timestamps must not decrease");
}

}  // namespace
}  // namespace sed
