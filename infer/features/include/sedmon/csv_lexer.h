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

#include <charconv>
#include <cstdint>
#include <cstring>
#include <string_view>
#include <system_error>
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
inline std::string_view TrimCsvField(std::string_view s) {
  const char* b = s.data();
  const char* e = b + s.size();
  while (b < e && (*b == ' ' || *b == '\t')) ++b;
  while (e > b && (e[-1] == ' ' || e[-1] == '\t')) --e;
  return std::string_view(b, static_cast<size_t>(e - b));
}
// Nothing but spaces and tabs (or nothing).
bool IsBlankCsvLine(std::string_view line);
// The empty-cell rule: an empty field (trimmed) is a missing value where the stream allows one.
inline bool IsMissingCell(std::string_view trimmed_field) { return trimmed_field.empty(); }
// All of field as a decimal number (no surrounding spaces: trim first). The common case (at most
// 19 digits, exponent within +-22) is computed directly, exactly rounded; the rest by from_chars.
// Inline: the corpus reader calls it for every value it reads.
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

// One line's fields, one at a time and without allocating (the corpus reader's hot loop: Next and
// Skip are inline, and an unquoted field costs one memchr).
class CsvFieldLexer {
 public:
  CsvFieldLexer(std::string_view line, CsvDialect dialect)
      : cur_(line.data()), end_(line.data() + line.size()), dialect_(dialect) {}
  // The next field, trimmed (quoted: without its quotes, untrimmed inside); false after the last
  // field, or on a quote error (then bad_quote()).
  bool Next(std::string_view* field) {
    if (done_) return false;
    if (dialect_.quotes && cur_ != end_ && *cur_ == '"') return NextQuoted(field);
    *field = TrimCsvField(Raw());
    return true;
  }
  // Steps over the next field without trimming it (a column nobody reads); false as Next.
  bool Skip() {
    if (done_) return false;
    if (dialect_.quotes && cur_ != end_ && *cur_ == '"') {
      std::string_view ignored;
      return NextQuoted(&ignored);
    }
    Raw();
    return true;
  }
  // No field left (a line always has at least one, possibly empty).
  bool at_end() const { return done_; }
  // Consumes the fields not read yet and returns how many there were (the separators counted,
  // not lexed, in an unquoted dialect).
  int SkipRest();
  bool bad_quote() const { return bad_quote_; }

 private:
  // The unquoted field at cur_, untrimmed; moves past its separator.
  std::string_view Raw() {
    const char* begin = cur_;
    const char* sep = static_cast<const char*>(
        std::memchr(begin, dialect_.separator, static_cast<size_t>(end_ - begin)));
    if (sep == nullptr) {
      done_ = true;
      cur_ = end_;
      return std::string_view(begin, static_cast<size_t>(end_ - begin));
    }
    cur_ = sep + 1;
    return std::string_view(begin, static_cast<size_t>(sep - begin));
  }
  bool NextQuoted(std::string_view* field);

  const char* cur_;
  const char* end_;
  CsvDialect dialect_;
  bool done_ = false;
  bool bad_quote_ = false;
};

// Every field of one line; false on a quote error (fields then holds those before it).
bool SplitCsvLine(std::string_view line, CsvDialect dialect, std::vector<std::string_view>* fields);

namespace internal {
inline constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                    1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                    1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
}  // namespace internal

// Clinger's fast path: a mantissa below 2^53 and a decimal exponent within +-22 are both exact
// doubles, so one multiplication or division rounds exactly as from_chars does (and is 3-4x
// faster); anything else goes to std::from_chars.
inline bool ParseCsvNumber(std::string_view field, double* v) {
  const char* b = field.data();
  const char* e = b + field.size();
  if (b != e && *b == '+') ++b;  // from_chars takes no '+'
  if (b == e) return false;
  const char* p = b;
  const bool negative = *p == '-';
  if (negative) ++p;
  uint64_t mantissa = 0;
  int digits = 0, exp10 = 0;
  for (; p != e && *p >= '0' && *p <= '9'; ++p, ++digits) mantissa = mantissa * 10 + (*p - '0');
  if (p != e && *p == '.') {
    for (++p; p != e && *p >= '0' && *p <= '9'; ++p, ++digits, --exp10) {
      mantissa = mantissa * 10 + (*p - '0');
    }
  }
  bool fast = digits > 0 && digits <= 19 && mantissa <= (uint64_t{1} << 53);
  if (fast && p != e && (*p == 'e' || *p == 'E')) {
    ++p;
    const bool exp_negative = p != e && *p == '-';
    if (p != e && (*p == '-' || *p == '+')) ++p;
    int x = 0, x_digits = 0;
    for (; p != e && *p >= '0' && *p <= '9' && x_digits < 4; ++p, ++x_digits)
      x = x * 10 + (*p - '0');
    fast = x_digits > 0;
    exp10 += exp_negative ? -x : x;
  }
  if (fast && p == e && exp10 >= -22 && exp10 <= 22) {
    double x = static_cast<double>(mantissa);
    x = exp10 < 0 ? x / internal::kPow10[-exp10] : x * internal::kPow10[exp10];
    *v = negative ? -x : x;
    return true;
  }
  auto [ptr, ec] = std::from_chars(b, e, *v);
  return ec == std::errc() && ptr == e;
}

}  // namespace sed
