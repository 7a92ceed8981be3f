#include "sedmon/csv_lexer.h"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <system_error>

namespace sed {
namespace {

constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                             1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

bool IsSpace(char c) { return c == ' ' || c == '\t'; }

}  // namespace

std::string_view StripUtf8Bom(std::string_view text) {
  if (text.size() >= 3 && std::memcmp(text.data(), "\xEF\xBB\xBF", 3) == 0) text.remove_prefix(3);
  return text;
}

std::string_view StripCr(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

std::string_view TrimCsvField(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && IsSpace(s[b])) ++b;
  while (e > b && IsSpace(s[e - 1])) --e;
  return s.substr(b, e - b);
}

bool IsBlankCsvLine(std::string_view line) {
  return std::all_of(line.begin(), line.end(), IsSpace);
}

// Clinger's fast path: a mantissa below 2^53 and a decimal exponent within +-22 are both exact
// doubles, so one multiplication or division rounds exactly as from_chars does (and is 3-4x
// faster); anything else goes to std::from_chars.
bool ParseCsvNumber(std::string_view field, double* v) {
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
    x = exp10 < 0 ? x / kPow10[-exp10] : x * kPow10[exp10];
    *v = negative ? -x : x;
    return true;
  }
  auto [ptr, ec] = std::from_chars(b, e, *v);
  return ec == std::errc() && ptr == e;
}

CsvLineReader::CsvLineReader(std::string_view text) {
  text = StripUtf8Bom(text);
  p_ = text.data();
  end_ = text.data() + text.size();
}

bool CsvLineReader::Next(std::string_view* line) {
  if (p_ == end_) return false;
  const char* nl = static_cast<const char*>(std::memchr(p_, '\n', static_cast<size_t>(end_ - p_)));
  const char* le = nl ? nl : end_;
  *line = StripCr(std::string_view(p_, static_cast<size_t>(le - p_)));
  p_ = nl ? nl + 1 : end_;
  ++line_;
  return true;
}

bool CsvFieldLexer::Next(std::string_view* field) {
  if (done_) return false;
  const char sep = dialect_.separator;
  if (dialect_.quotes && pos_ < line_.size() && line_[pos_] == '"') {
    size_t j = pos_ + 1;
    while (true) {
      if (j >= line_.size()) {  // no closing quote
        done_ = bad_quote_ = true;
        return false;
      }
      if (line_[j] == '"') {
        if (j + 1 < line_.size() && line_[j + 1] == '"') {
          j += 2;
          continue;
        }
        break;
      }
      ++j;
    }
    *field = line_.substr(pos_ + 1, j - pos_ - 1);
    pos_ = j + 1;
    if (pos_ < line_.size() && line_[pos_] != sep) {  // text after the closing quote
      done_ = bad_quote_ = true;
      return false;
    }
  } else {
    const size_t e = line_.find(sep, pos_);
    *field = TrimCsvField(line_.substr(pos_, e == std::string_view::npos ? e : e - pos_));
    pos_ = e == std::string_view::npos ? line_.size() : e;
  }
  if (pos_ >= line_.size()) {
    done_ = true;
  } else {
    ++pos_;  // past the separator
  }
  return true;
}

int CsvFieldLexer::SkipRest() {
  if (done_) return 0;
  if (!dialect_.quotes) {
    done_ = true;
    return static_cast<int>(std::count(line_.begin() + static_cast<std::ptrdiff_t>(pos_),
                                       line_.end(), dialect_.separator)) +
           1;
  }
  int n = 0;
  std::string_view field;
  while (Next(&field)) ++n;
  return n;
}

bool SplitCsvLine(std::string_view line, CsvDialect dialect,
                  std::vector<std::string_view>* fields) {
  fields->clear();
  CsvFieldLexer lexer(line, dialect);
  std::string_view field;
  while (lexer.Next(&field)) fields->push_back(field);
  return !lexer.bad_quote();
}

}  // namespace sed
