#include "session_fanout.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

// One --csv per session: the session's name before the extension, the folder kept.
TEST(SessionFanoutTest, SessionCsvPathPutsTheNameBeforeTheExtension) {
  EXPECT_EQ(SessionCsvPath("out/decisions.csv", "face1"), "out/decisions.face1.csv");
  EXPECT_EQ(SessionCsvPath("decisions", "rec_a"), "decisions.rec_a");
  EXPECT_EQ(SessionCsvPath("/tmp/a.b/d.csv", "rec-face0"), "/tmp/a.b/d.rec-face0.csv");
  EXPECT_EQ(SessionCsvPath("/tmp/a.b/d", "x"), "/tmp/a.b/d.x");
}

// --watch-files: the four names in any order, each once; another word is named in the error.
TEST(SessionFanoutTest, ParseWatchFiles) {
  FanoutOptions o;
  EXPECT_EQ(o.watch_files.size(), 4u);  // the default: corpus synth's four files
  ASSERT_TRUE(ParseWatchFiles("robot,openface,robot", &o).ok());
  ASSERT_EQ(o.watch_files.size(), 2u);
  EXPECT_STREQ(o.watch_files[0].file, "robot.csv");
  EXPECT_STREQ(o.watch_files[1].file, "openface.csv");
  Status bad = ParseWatchFiles("openface,face", &o);
  EXPECT_EQ(bad.message(),
            "'face' is not a file of a recording folder: expected a comma-separated list of "
            "openface, opensmile, robot, dialog");
  EXPECT_FALSE(ParseWatchFiles("", &o).ok());
}

}  // namespace
}  // namespace sed
