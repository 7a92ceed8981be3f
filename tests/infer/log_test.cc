#include "sedmon/log.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

TEST(LogTest, KeyValueWithQuoting) {
  EXPECT_EQ(FormatLogFields(LogLevel::kInfo, "hello", {{"conn", "3"}, {"robot", "pepper 7"}}),
            "level=info event=hello conn=3 robot=\"pepper 7\"");
  EXPECT_EQ(FormatLogFields(LogLevel::kWarn, "e", {{"m", "a=\"b\"\nc"}, {"empty", ""}}),
            "level=warn event=e m=\"a=\\\"b\\\"\\nc\" empty=\"\"");
}

}  // namespace
}  // namespace sed
