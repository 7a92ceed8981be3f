#pragma once
// The one CSV lexer of every tool file sedmon reads (OpenFace, openSMILE, robot and dialog CSVs,
// Py-Feat's Detector CSV), offline (train/corpus) and live (tools/live), so that a line means the
// same to training as to the robot's stream. Its rules:
//   - a UTF-8 byte order mark before the first line is dropped (a file saved by a spreadsheet);
//   - a line ends at '\n'; a '\r' before it is dropped (CRLF files);
//   - a line of nothing but spaces and tabs is blank: readers skip it;
//   - fields are separated by one character (',' or openSMILE's ';') and trimmed of spaces and
//   tabs;
//   - with CsvDialect::quotes (pandas' to_csv, Py-Feat), a field whose first character is '"' runs
//     to the next lone '"' and is returned without its quotes ("" inside stays doubled: no field
//     sedmon reads is quoted text); anything but the separator after the closing quote, or no
//     closing quote, is an error;
//   - an empty field (after trimming) is a missing value where the stream allows one
//     (IsMissingCell), and a number is read by ParseCsvNumber (bit-identical to std::from_chars,
//     '+' allowed).
// Pure functions over caller-owned text: every view points into it. Thread-safety: none needed.

#include <string_view>
#include <vector>

namespace sed {

struct CsvDialect {
  char separator = ',';
  bool quotes = false;
};

// text without a leading UTF-8 byte order mark.
std::string_view StripUtf8Bom(std::string_view text);
// A line without its trailing '\r' (a line already cut at '\n').
std::string_view StripCr(std::string_view line);
// field without leading and trailing spaces and tabs.
std::string_view TrimCsvField(std::string_view field);
// Nothing but spaces and tabs (or nothing).
bool IsBlankCsvLine(std::string_view line);
// The empty-cell rule: an empty field (trimmed) is a missing value where the stream allows one.
inline bool IsMissingCell(std::string_view trimmed_field) { return trimmed_field.empty(); }
// All of field as a decimal number (no surrounding spaces: trim first). The common case (at most
// 19 digits, exponent within +-22) is computed directly, exactly rounded; the rest by from_chars.
bool ParseCsvNumber(std::string_view field, double* v);

// The lines of a whole file's text, BOM dropped, each without its '\r', numbered from 1.
class CsvLineReader {
 public:
  explicit CsvLineReader(std::string_view text);
  // The next line; false at the end of the text.
  bool Next(std::string_view* line);
  // The number of the line Next returned last (0 before the first).
  int line() const { return line_; }
  // The text not read yet.
  std::string_view rest() const { return std::string_view(p_, static_cast<size_t>(end_ - p_)); }

 private:
  const char* p_;
  const char* end_;
  int line_ = 0;
};

// One line's fields, one at a time and without allocating (the corpus reader's hot loop).
class CsvFieldLexer {
 public:
  CsvFieldLexer(std::string_view line, CsvDialect dialect) : line_(line), dialect_(dialect) {}
  // The next field, trimmed (quoted: without its quotes, untrimmed inside); false after the last
  // field, or on a quote error (then bad_quote()).
  bool Next(std::string_view* field);
  // Consumes the fields not read yet and returns how many there were (the separators counted,
  // not lexed, in an unquoted dialect).
  int SkipRest();
  bool bad_quote() const { return bad_quote_; }

 private:
  std::string_view line_;
  CsvDialect dialect_;
  size_t pos_ = 0;
  bool done_ = false;
  bool bad_quote_ = false;
};

// Every field of one line; false on a quote error (fields then holds those before it).
bool SplitCsvLine(std::string_view line, CsvDialect dialect, std::vector<std::string_view>* fields);

}  // namespace sed
