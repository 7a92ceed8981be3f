#include "sedmon/status.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

Status FailsWith(StatusCode code) { return Status(code, "because"); }

Status Chain(bool fail) {
  SED_RETURN_IF_ERROR(fail ? Status::NotFound("missing.csv") : Status::Ok());
  return Status::Internal("reached the end");
}

StatusOr<int> Half(int x) {
  if (x % 2) return Status::InvalidArgument(std::to_string(x) + " is odd");
  return x / 2;
}

StatusOr<int> Quarter(int x) {
  SED_ASSIGN_OR_RETURN(int h, Half(x));
  SED_ASSIGN_OR_RETURN(int q, Half(h));
  return q;
}

TEST(StatusTest, OkIsOk) {
  EXPECT_TRUE(Status::Ok().ok());
  EXPECT_EQ(Status::Ok().ToString(), "OK");
}

TEST(StatusTest, ErrorCarriesCodeAndMessage) {
  Status s = FailsWith(StatusCode::kIoError);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_EQ(s.ToString(), "I/O error: because");
  EXPECT_EQ(s.WithContext("a.csv:3").ToString(), "I/O error: a.csv:3: because");
}

TEST(StatusTest, ReturnIfErrorStopsEarly) {
  EXPECT_EQ(Chain(true).code(), StatusCode::kNotFound);
  EXPECT_EQ(Chain(false).code(), StatusCode::kInternal);
}

TEST(StatusTest, AssignOrReturn) {
  ASSERT_TRUE(Quarter(8).ok());
  EXPECT_EQ(*Quarter(8), 2);
  EXPECT_EQ(Quarter(6).status().message(), "3 is odd");
  EXPECT_EQ(Quarter(5).status().message(), "5 is odd");
}

TEST(StatusTest, StatusOrFromOkStatusIsAnError) {
  StatusOr<int> s = Status::Ok();
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kInternal);
}

// A Status is one owned pointer: copies are deep and independent, a move leaves the source OK,
// self-assignment keeps the value, an OK code with a message is OK and says nothing, and OK is the
// size of a pointer.
TEST(StatusTest, CopiesMovesAndTheOkCode) {
  static_assert(sizeof(Status) == sizeof(void*));
  Status a = Status::NotFound("a.csv");
  Status b = a;
  EXPECT_EQ(b.ToString(), "not found: a.csv");
  b = b.WithContext("x");
  EXPECT_EQ(a.message(), "a.csv");  // the copy changed, not the original
  EXPECT_EQ(b.message(), "x: a.csv");
  Status& same = a;
  a = same;
  EXPECT_EQ(a.message(), "a.csv");
  Status c = std::move(a);
  EXPECT_EQ(c.code(), StatusCode::kNotFound);
  EXPECT_TRUE(a.ok());  // NOLINT(bugprone-use-after-move): the moved-from state is specified
  EXPECT_EQ(a.message(), "");
  c = Status::Ok();
  EXPECT_TRUE(c.ok());
  const Status ok_with_text(StatusCode::kOk, "ignored");
  EXPECT_TRUE(ok_with_text.ok());
  EXPECT_EQ(ok_with_text.message(), "");
  EXPECT_EQ(ok_with_text.code(), StatusCode::kOk);
}

}  // namespace
}  // namespace sed
