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

}  // namespace
}  // namespace sed
