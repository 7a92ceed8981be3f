#include "sedmon/token_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "sedmon/limits.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

class TokenFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::string(SED_BINARY_DIR) + "/test_tmp/token_file";
    fs::create_directories(dir_);
  }
  std::string Write(const std::string& name, const std::string& text, mode_t mode = 0600) {
    const std::string path = dir_ + "/" + name;
    fs::remove(path);
    std::ofstream(path, std::ios::binary) << text;
    ::chmod(path.c_str(), mode);
    return path;
  }
  std::string dir_;
};

TEST_F(TokenFileTest, TrailingNewlineIsStripped) {
  std::string token, error;
  ASSERT_TRUE(ReadTokenFile(Write("lf", "s3cret-token\n"), &token, &error)) << error;
  EXPECT_EQ(token, "s3cret-token");
  ASSERT_TRUE(ReadTokenFile(Write("crlf", "s3cret-token\r\n"), &token, &error)) << error;
  EXPECT_EQ(token, "s3cret-token");
  ASSERT_TRUE(ReadTokenFile(Write("bare", "s3cret token"), &token, &error)) << error;
  EXPECT_EQ(token, "s3cret token");
}

TEST_F(TokenFileTest, ErrorsNameTheFileAndNeverTheToken) {
  std::string token = "unchanged", error;
  const std::string empty = Write("empty", "\n");
  EXPECT_FALSE(ReadTokenFile(empty, &token, &error));
  EXPECT_NE(error.find(empty), std::string::npos) << error;
  EXPECT_NE(error.find("empty"), std::string::npos) << error;

  const std::string missing = dir_ + "/no-such-file";
  EXPECT_FALSE(ReadTokenFile(missing, &token, &error));
  EXPECT_NE(error.find(missing), std::string::npos) << error;
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;

  for (mode_t mode : {0640, 0604, 0660, 0610}) {
    const std::string open = Write("open", "s3cret-token\n", mode);
    EXPECT_FALSE(ReadTokenFile(open, &token, &error)) << std::oct << mode;
    EXPECT_NE(error.find("chmod 600 " + open), std::string::npos) << error;
    EXPECT_EQ(error.find("s3cret"), std::string::npos) << error;
  }
  EXPECT_FALSE(ReadTokenFile(dir_, &token, &error));
  EXPECT_NE(error.find("not a regular file"), std::string::npos) << error;

  EXPECT_FALSE(ReadTokenFile(Write("two", "s3cret\nmore\n"), &token, &error));
  EXPECT_NE(error.find("more than one line"), std::string::npos) << error;
  EXPECT_EQ(error.find("s3cret"), std::string::npos) << error;
  EXPECT_EQ(token, "unchanged");
}

TEST_F(TokenFileTest, SizeLimitIsCrossed) {
  std::string token, error;
  ASSERT_TRUE(ReadTokenFile(Write("max", std::string(kMaxAuthTokenBytes, 'x')), &token, &error))
      << error;
  EXPECT_EQ(token.size(), kMaxAuthTokenBytes);
  EXPECT_FALSE(
      ReadTokenFile(Write("over", std::string(kMaxAuthTokenBytes + 1, 'x')), &token, &error));
  EXPECT_NE(error.find("more than the 4096"), std::string::npos) << error;
}

TEST_F(TokenFileTest, UnreadableFileIsAnError) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads any file";
  std::string token, error;
  const std::string locked = Write("locked", "s3cret\n", 0200);
  EXPECT_FALSE(ReadTokenFile(locked, &token, &error));
  EXPECT_NE(error.find(locked), std::string::npos) << error;
  EXPECT_NE(error.find("Permission denied"), std::string::npos) << error;
}

}  // namespace
}  // namespace sed
