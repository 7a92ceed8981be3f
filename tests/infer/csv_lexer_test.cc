#include "sedmon/csv_lexer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <charconv>
#include <cstring>
#include <string>
#include <vector>

namespace sed {
namespace {

using ::testing::ElementsAre;

std::vector<std::string> Lines(std::string_view text) {
  CsvLineReader reader(text);
  std::vector<std::string> out;
  std::string_view line;
  while (reader.Next(&line)) out.emplace_back(line);
  return out;
}

std::vector<std::string> Fields(std::string_view line, CsvDialect d = {}) {
  std::vector<std::string_view> views;
  EXPECT_TRUE(SplitCsvLine(line, d, &views)) << line;
  return std::vector<std::string>(views.begin(), views.end());
}

TEST(CsvLexerTest, LinesDropTheBomAndCarriageReturnsAndAreNumberedFromOne) {
  CsvLineReader reader(
      "\xEF\xBB\xBF"
      "a,b\r\n1,2\n\n3,4");
  std::string_view line;
  ASSERT_TRUE(reader.Next(&line));
  EXPECT_EQ(line, "a,b");
  EXPECT_EQ(reader.line(), 1);
  ASSERT_TRUE(reader.Next(&line));
  EXPECT_EQ(line, "1,2");
  EXPECT_EQ(reader.rest(), "\n3,4");
  ASSERT_TRUE(reader.Next(&line));
  EXPECT_EQ(line, "");
  ASSERT_TRUE(reader.Next(&line));
  EXPECT_EQ(line, "3,4");  // a last line without '\n'
  EXPECT_EQ(reader.line(), 4);
  EXPECT_FALSE(reader.Next(&line));
  // A BOM only at the start of the text; elsewhere it is data.
  EXPECT_THAT(Lines("x\n\xEF\xBB\xBFy"), ElementsAre("x", "\xEF\xBB\xBFy"));
  EXPECT_THAT(Lines(""), ElementsAre());
  EXPECT_EQ(StripCr("a\r"), "a");
  EXPECT_EQ(StripCr("a\r\r"), "a\r");
}

TEST(CsvLexerTest, FieldsAreTrimmedOfSpacesAndTabsOnly) {
  EXPECT_THAT(Fields(" a ,\tb\t, c d ,"), ElementsAre("a", "b", "c d", ""));
  EXPECT_THAT(Fields("1;2; 3", CsvDialect{';', false}), ElementsAre("1", "2", "3"));
  EXPECT_THAT(Fields("1,2;3", CsvDialect{';', false}), ElementsAre("1,2", "3"));
  EXPECT_THAT(Fields(""), ElementsAre(""));
  EXPECT_THAT(Fields(",,"), ElementsAre("", "", ""));
  EXPECT_TRUE(IsBlankCsvLine(" \t "));
  EXPECT_TRUE(IsBlankCsvLine(""));
  EXPECT_FALSE(IsBlankCsvLine(" , "));
  EXPECT_TRUE(IsMissingCell(TrimCsvField("  ")));
  EXPECT_FALSE(IsMissingCell(TrimCsvField(" 0 ")));
}

TEST(CsvLexerTest, QuotesOnlyInAQuotingDialect) {
  const CsvDialect pandas{',', true};
  EXPECT_THAT(Fields("\"a,b\",1,\"say \"\"hi\"\"\"", pandas),
              ElementsAre("a,b", "1", "say \"\"hi\"\""));
  EXPECT_THAT(Fields("\"\",x", pandas), ElementsAre("", "x"));
  // Not quoting: quotes are data.
  EXPECT_THAT(Fields("\"a,b\"", CsvDialect{}), ElementsAre("\"a", "b\""));
  std::vector<std::string_view> f;
  EXPECT_FALSE(SplitCsvLine("1,\"open", pandas, &f));  // no closing quote
  EXPECT_THAT(f, ElementsAre("1"));
  EXPECT_FALSE(SplitCsvLine("\"a\"b,1", pandas, &f));  // text after the closing quote
  EXPECT_FALSE(SplitCsvLine("\"a\"\"", pandas, &f));   // the last quote is doubled: still open
}

TEST(CsvLexerTest, SkipRestCountsTheFieldsNotRead) {
  for (const CsvDialect d : {CsvDialect{',', false}, CsvDialect{',', true}}) {
    CsvFieldLexer lexer("a,b,c,,e", d);
    std::string_view field;
    ASSERT_TRUE(lexer.Next(&field));
    ASSERT_TRUE(lexer.Next(&field));
    EXPECT_EQ(field, "b");
    EXPECT_EQ(lexer.SkipRest(), 3);
    EXPECT_FALSE(lexer.Next(&field));
    EXPECT_EQ(lexer.SkipRest(), 0);
  }
  CsvFieldLexer last("a", CsvDialect{});
  std::string_view field;
  ASSERT_TRUE(last.Next(&field));
  EXPECT_EQ(last.SkipRest(), 0);
}

TEST(CsvLexerTest, NumbersAreBitIdenticalToFromChars) {
  const char* const texts[] = {"0",
                               "-0",
                               "1",
                               "+1.5",
                               "0.1",
                               "3.14159",
                               "1e-5",
                               "-2.5E+3",
                               "1e22",
                               "1e23",
                               "123456789012345678",
                               "1234567890123456789012",
                               "4.9e-324",
                               "1.7976931348623157e308",
                               "0.000001",
                               "5.",
                               ".5",
                               "9007199254740993",
                               "nan",
                               "inf",
                               "-inf"};
  for (const char* t : texts) {
    double ours = -1;
    ASSERT_TRUE(ParseCsvNumber(t, &ours)) << t;
    const char* b = t[0] == '+' ? t + 1 : t;
    double theirs = -2;
    std::from_chars(b, t + std::strlen(t), theirs);
    EXPECT_EQ(std::memcmp(&ours, &theirs, sizeof ours), 0) << t << ": " << ours << " vs " << theirs;
  }
  for (const char* bad : {"", "+", "-", "1,5", "1 ", " 1", "e5", "1e", "0x10", "++1", "1.2.3"}) {
    double v = 0;
    EXPECT_FALSE(ParseCsvNumber(bad, &v)) << "'" << bad << "'";
  }
}

}  // namespace
}  // namespace sed
