#include "follow_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace sed {
namespace {

std::vector<std::string> Texts(const std::vector<Line>& lines) {
  std::vector<std::string> out;
  for (const Line& l : lines) out.push_back(l.text);
  return out;
}

TEST(LineSplitterTest, PartialLastLineIsHeldBackUntilItsNewline) {
  LineSplitter s;
  std::vector<Line> lines;
  s.Feed("a,1\nb,", &lines);
  EXPECT_EQ(Texts(lines), std::vector<std::string>{"a,1"});
  EXPECT_TRUE(s.has_partial());
  s.Feed("2", &lines);
  EXPECT_EQ(lines.size(), 1u);
  s.Feed("\nc", &lines);
  EXPECT_EQ(Texts(lines), (std::vector<std::string>{"a,1", "b,2"}));
  EXPECT_EQ(lines[1].number, 2);
  Line last;
  ASSERT_TRUE(s.Finish(&last));
  EXPECT_EQ(last.text, "c");
  EXPECT_EQ(last.number, 3);
  EXPECT_FALSE(s.Finish(&last));
}

TEST(LineSplitterTest, CrlfIsOneNewlineEvenWhenSplitBetweenReads) {
  LineSplitter s;
  std::vector<Line> lines;
  s.Feed("x\r\ny\r", &lines);
  s.Feed("\n\r\n", &lines);
  EXPECT_EQ(Texts(lines), (std::vector<std::string>{"x", "y", ""}));
}

TEST(LineSplitterTest, EveryCutOfAFileGivesTheSameLines) {
  const std::string text = "h1,h2\r\n1, 2\n\n3,4\r\n";
  for (size_t cut = 0; cut <= text.size(); ++cut) {
    LineSplitter s;
    std::vector<Line> lines;
    s.Feed(text.substr(0, cut), &lines);
    s.Feed(text.substr(cut), &lines);
    EXPECT_EQ(Texts(lines), (std::vector<std::string>{"h1,h2", "1, 2", "", "3,4"})) << cut;
    EXPECT_FALSE(s.has_partial());
  }
}

class FileFollowerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("sed_follow_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "f.csv").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  void Append(const std::string& text) {
    std::ofstream f(path_, std::ios::app | std::ios::binary);
    f << text;
  }
  void Rewrite(const std::string& text) {
    std::ofstream f(path_, std::ios::trunc | std::ios::binary);
    f << text;
  }
  FileFollower::Poll Read(FileFollower* f, std::vector<Line>* lines) {
    auto p = f->Read(lines);
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    return p.ok() ? *p : FileFollower::Poll{};
  }
  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(FileFollowerTest, AFileThatAppearsLaterIsWaitedFor) {
  FileFollower f(path_);
  std::vector<Line> lines;
  FileFollower::Poll p = Read(&f, &lines);
  EXPECT_FALSE(f.exists());
  EXPECT_FALSE(p.grew);
  Append("a\nb");
  p = Read(&f, &lines);
  EXPECT_TRUE(f.exists());
  EXPECT_TRUE(p.grew);
  EXPECT_FALSE(p.restarted);
  EXPECT_EQ(Texts(lines), std::vector<std::string>{"a"});
  Append("\n");
  Read(&f, &lines);
  EXPECT_EQ(Texts(lines), (std::vector<std::string>{"a", "b"}));
  p = Read(&f, &lines);
  EXPECT_FALSE(p.grew);
}

TEST_F(FileFollowerTest, TruncatedAndRewrittenIsARestartFromTheFirstLine) {
  Append("header\n1\n2\n");
  FileFollower f(path_);
  std::vector<Line> lines;
  Read(&f, &lines);
  ASSERT_EQ(lines.size(), 3u);
  Rewrite("header\n");  // shorter than what was read: the tool started again
  lines.clear();
  FileFollower::Poll p = Read(&f, &lines);
  EXPECT_TRUE(p.restarted);
  EXPECT_EQ(Texts(lines), std::vector<std::string>{"header"});
  EXPECT_EQ(lines[0].number, 1);
  lines.clear();
  Append("9\n");
  p = Read(&f, &lines);
  EXPECT_FALSE(p.restarted);
  EXPECT_EQ(Texts(lines), std::vector<std::string>{"9"});
  EXPECT_EQ(lines[0].number, 2);
}

TEST_F(FileFollowerTest, ReplacedByAnotherFileIsARestartEvenWhenLonger) {
  Append("h\n1\n");
  FileFollower f(path_);
  std::vector<Line> lines;
  Read(&f, &lines);
  const std::string other = (dir_ / "new.csv").string();
  {
    std::ofstream o(other);
    o << "h\n10\n11\n12\n";
  }
  std::filesystem::rename(other, path_);  // a new inode under the same name
  lines.clear();
  FileFollower::Poll p = Read(&f, &lines);
  EXPECT_TRUE(p.restarted);
  EXPECT_EQ(Texts(lines), (std::vector<std::string>{"h", "10", "11", "12"}));
}

TEST_F(FileFollowerTest, APartialLineIsDroppedAtARestart) {
  Append("h\n1,2");
  FileFollower f(path_);
  std::vector<Line> lines;
  Read(&f, &lines);
  Rewrite("h\n");
  lines.clear();
  Read(&f, &lines);
  Append("3\n");
  Read(&f, &lines);
  EXPECT_EQ(Texts(lines), (std::vector<std::string>{"h", "3"}));
}

TEST_F(FileFollowerTest, ARemovedFileIsWaitedForAgain) {
  Append("h\n1\n");
  FileFollower f(path_);
  std::vector<Line> lines;
  Read(&f, &lines);
  std::filesystem::remove(path_);
  lines.clear();
  FileFollower::Poll p = Read(&f, &lines);
  EXPECT_FALSE(p.restarted);
  EXPECT_TRUE(lines.empty());
  Append("h\n");
  p = Read(&f, &lines);
  EXPECT_TRUE(p.restarted);
  EXPECT_EQ(Texts(lines), std::vector<std::string>{"h"});
}

}  // namespace
}  // namespace sed
