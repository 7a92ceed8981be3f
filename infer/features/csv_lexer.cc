#include "sedmon/csv_lexer.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

namespace sed {

std::string_view StripUtf8Bom(std::string_view text) {
  if (text.size() >= 3 && std::memcmp(text.data(), "\xEF\xBB\xBF", 3) == 0) text.remove_prefix(3);
  return text;
}

std::string_view StripCr(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

bool IsBlankCsvLine(std::string_view line) { return TrimCsvField(line).empty(); }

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

bool CsvFieldLexer::NextQuoted(std::string_view* field) {
  const char* j = cur_ + 1;
  while (true) {
    if (j == end_) {  // no closing quote
      done_ = bad_quote_ = true;
      return false;
    }
    if (*j == '"') {
      if (j + 1 != end_ && j[1] == '"') {
        j += 2;
        continue;
      }
      break;
    }
    ++j;
  }
  *field = std::string_view(cur_ + 1, static_cast<size_t>(j - cur_ - 1));
  cur_ = j + 1;
  if (cur_ == end_) {
    done_ = true;
  } else if (*cur_ != dialect_.separator) {  // text after the closing quote
    done_ = bad_quote_ = true;
    return false;
  } else {
    ++cur_;  // past the separator
  }
  return true;
}

int CsvFieldLexer::SkipRest() {
  if (done_) return 0;
  if (!dialect_.quotes) {
    done_ = true;
    return static_cast<int>(std::count(cur_, end_, dialect_.separator)) + 1;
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
