#include "sedmon/stream_csv.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "sedmon/bad_rows.h"
#include "sedmon/csv_lexer.h"

namespace sed {
namespace {

// Roles of a header column; a value >= 0 is the index of the stream value it fills.
// kRangeOnly: a column sedmon does not read but whose documented range is checked.
enum Role : int { kIgnore = -1, kTime = -2, kSuccess = -3, kFaceId = -4, kRangeOnly = -5 };

struct WantedColumn {
  std::string name;
  int role;
  bool required = true;
};

struct TableSpec {
  StreamId stream = StreamId::kRobot;
  char delim = ',';
  std::vector<WantedColumn> columns;         // timestamp first
  const InputMapping* mapping = nullptr;     // value columns' transforms into model space
  std::array<int, kMaxStreamWidth> int_max;  // >= 0: the value must be an integer 0..int_max
  bool empty_is_missing = false;             // else an empty cell is an error
  // A value column absent from the header is missing on every row (listed in the stats) instead of
  // an error; at least one value column must be present.
  bool value_columns_optional = false;
  BadRowPolicy bad_rows = BadRowPolicy::kFail;
  int face = kDefaultFaceId;   // OpenFace: the face whose rows are samples (sedmon/face_rows.h)
  bool strict_ranges = false;  // a value outside DocumentedRanges is a bad row, not a count

  TableSpec() { int_max.fill(-1); }
};

// Asks for transparent huge pages on a large buffer that is not touched yet. Page faults cost ~4 us
// each on our VMs (1 s per 200 MB of 4 KiB pages, measured), more than parsing the bytes; with huge
// pages they vanish. Only a hint: a no-op where THP is off or the range is too small.
void AdviseHugePages(const void* data, size_t bytes) {
  constexpr uintptr_t kHugePage = uintptr_t{2} << 20;
  if (bytes < 4 * kHugePage) return;
  const uintptr_t b = (reinterpret_cast<uintptr_t>(data) + kHugePage - 1) & ~(kHugePage - 1);
  const uintptr_t e = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kHugePage - 1);
  if (e > b) ::madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
}

std::string RangeText(const DocumentedRange& r) {
  if (r.binary) return "0 or 1";
  char text[64];
  std::snprintf(text, sizeof text, "%g to %g", r.lo, r.hi);
  return text;
}

std::string Quote(std::string_view s) {
  constexpr size_t kMaxShown = 40;
  if (s.size() > kMaxShown) return "'" + std::string(s.substr(0, kMaxShown)) + "...'";
  return "'" + std::string(s) + "'";
}

StatusOr<std::vector<Sample>> ParseTable(std::string_view text, const std::string& source,
                                         const TableSpec& spec, StreamFileStats* stats_out) {
  StreamFileStats local_stats;
  StreamFileStats& stats = stats_out ? *stats_out : local_stats;
  stats = StreamFileStats();
  CsvLineReader reader(text);  // the one lexer's rules (sedmon/csv_lexer.h): BOM, CRLF, fields
  const CsvDialect dialect{spec.delim, /*quotes=*/false};
  const int width = GetStreamInfo(spec.stream).width;
  const int first_feature = GetStreamInfo(spec.stream).first_feature;
  auto error = [&](int line, const std::string& what) {
    return Status::InvalidArgument(source + ":" + std::to_string(line) + ": " + what);
  };

  // Header.
  std::string_view header;
  do {
    if (!reader.Next(&header)) {
      return error(std::max(reader.line(), 1), "empty file: expected a header line");
    }
  } while (IsBlankCsvLine(header));
  const int header_line = reader.line();
  std::string what;  // why the current row is bad; empty while it is good
  std::vector<std::string> names;
  {
    CsvFieldLexer header_fields(header, dialect);
    std::string_view name;
    while (header_fields.Next(&name)) names.emplace_back(name);
  }
  const int num_fields = static_cast<int>(names.size());
  std::vector<int> roles(names.size(), kIgnore);
  int last_used = -1;
  uint64_t absent_mask = 0;  // value columns the header lacks: missing on every row
  for (const WantedColumn& want : spec.columns) {
    int found = -1;
    for (int c = 0; c < num_fields; ++c) {
      if (names[c] != want.name) continue;
      if (found >= 0) {
        return error(header_line, "column '" + want.name + "' appears twice in the header");
      }
      found = c;
    }
    if (found < 0 && want.role >= 0 && spec.value_columns_optional) {
      absent_mask |= uint64_t{1} << want.role;
      stats.missing_columns.push_back(want.name);
      stats.missing_features.push_back(RawFeatureNames()[first_feature + want.role]);
      continue;
    }
    if (found < 0) {
      if (!want.required) continue;
      return error(header_line, "missing column '" + want.name + "' in the header (" +
                                    std::to_string(num_fields) + " columns, separator '" +
                                    std::string(1, spec.delim) + "')");
    }
    if (roles[found] != kIgnore) {
      return error(header_line, "column '" + want.name + "' is mapped to two features");
    }
    roles[found] = want.role;
    last_used = std::max(last_used, found);
    stats.used_columns.push_back(want.name);
  }

  const uint64_t all_missing = (uint64_t{1} << width) - 1;
  if (absent_mask == all_missing) {
    const InputMapping& m = *spec.mapping;
    return error(header_line, "none of the " + std::to_string(width) + " value columns (" +
                                  m[first_feature].column + " ... " +
                                  m[first_feature + width - 1].column + ") is in the header");
  }

  // Documented ranges of the header's columns (read or not): checked on every row.
  std::vector<const DocumentedRange*> range_of(names.size(), nullptr);
  std::vector<StreamFileStats::OutOfRange> outside(names.size());
  for (int c = 0; c < num_fields; ++c) {
    range_of[c] = FindDocumentedRange(spec.stream, names[c]);
    if (range_of[c] == nullptr) continue;
    if (roles[c] == kIgnore) roles[c] = kRangeOnly;
    last_used = std::max(last_used, c);
  }
  // True when v lies outside column c's documented range: counted, or with strict ranges the
  // row's error.
  auto out_of_range = [&](int c, double v, std::string_view field) {
    const DocumentedRange* r = range_of[c];
    if (r == nullptr) return false;
    if (r->binary ? (v == 0 || v == 1) : (v >= r->lo && v <= r->hi)) return false;
    StreamFileStats::OutOfRange& o = outside[c];
    if (o.count++ == 0) o.first_line = reader.line();
    if (!spec.strict_ranges) return false;
    what = "column '" + names[c] + "': " + Quote(field) + " is outside " + r->tool +
           "'s documented range " + RangeText(*r) + " (--strict-ranges)";
    return true;
  };

  std::vector<Sample> samples;
  const std::string_view rows = reader.rest();
  samples.reserve(static_cast<size_t>(std::count(rows.begin(), rows.end(), '\n')) + 1);
  AdviseHugePages(samples.data(), samples.capacity() * sizeof(Sample));
  double prev_t = -std::numeric_limits<double>::infinity();
  // The one bad-row rule (sedmon/bad_rows.h): a row that fails any check below is an error, or
  // with kSkip dropped whole, counted, its time not taken.
  BadRows bad(spec.bad_rows);
  std::string_view line;
  while (reader.Next(&line)) {
    if (line.empty() || ((line[0] == ' ' || line[0] == '\t') && IsBlankCsvLine(line))) continue;
    Sample s;
    s.stream = spec.stream;
    s.missing_mask = absent_mask;
    double success = 1, face_id = 0;
    CsvFieldLexer fields(line, dialect);
    std::string_view field;
    int col = 0;
    what.clear();
    while (!fields.at_end()) {
      const int role = col < num_fields ? roles[col] : kIgnore;
      if (role == kIgnore) {
        fields.Skip();  // a column nobody reads is not trimmed
      } else if (role == kRangeOnly) {
        // Not read: only a number outside its range counts (anything else is not ours to judge).
        fields.Next(&field);
        double v = 0;
        if (ParseCsvNumber(field, &v) && std::isfinite(v) && out_of_range(col, v, field)) break;
      } else {
        fields.Next(&field);
        double v = 0;
        if (IsMissingCell(field) && role >= 0 && spec.empty_is_missing) {
          s.missing_mask |= uint64_t{1} << role;
        } else if (!ParseCsvNumber(field, &v) || !std::isfinite(v)) {
          what = "column '" + names[col] + "' (field " + std::to_string(col + 1) +
                 "): expected a " + (std::isnan(v) || std::isinf(v) ? "finite " : "") +
                 "number, found " + (field.empty() ? "an empty field" : Quote(field));
          break;
        } else if (out_of_range(col, v, field)) {
          break;
        } else if (role >= 0) {
          if (spec.int_max[role] >= 0) {
            if (Status s = CheckIntegerField(names[col], field, v, spec.int_max[role]); !s.ok()) {
              what = s.message();
              break;
            }
          }
          // The value as a robot would send it (a float), then the one transform into model
          // space that the daemon also applies (sedmon/features.h InputMapping::ToModel).
          const float raw = static_cast<float>(v);
          const float x =
              std::isfinite(raw) ? spec.mapping->ToModel(first_feature + role, raw) : raw;
          if (!std::isfinite(x)) {
            what =
                "column '" + names[col] + "': " + Quote(field) +
                (std::isfinite(raw) ? " gives a non-finite model input" : " does not fit a float");
            break;
          }
          s.values[role] = x;
        } else if (role == kTime) {
          s.t = v;
        } else if (role == kSuccess) {
          success = v;
        } else {
          face_id = v;
        }
      }
      ++col;
      if (col > last_used) {  // count the rest without looking at it
        col += fields.SkipRest();
        break;
      }
    }
    if (what.empty() && col != num_fields) {
      what = "expected " + std::to_string(num_fields) + " fields (as the header on line " +
             std::to_string(header_line) + "), found " + std::to_string(col);
    }
    if (what.empty()) {
      if (Status order = CheckRowTime(spec.columns[0].name, s.t, prev_t); !order.ok()) {
        what = order.message();
      }
    }
    if (!what.empty()) {
      SED_RETURN_IF_ERROR(bad.Add(source + ":" + std::to_string(reader.line()) + ": " + what));
      continue;
    }
    ++stats.rows;
    prev_t = s.t;
    if (!IsRowOfFace(success, face_id, spec.face)) {
      ++(success == 0 ? stats.rows_no_face : stats.rows_other_face);
      continue;
    }
    if (s.missing_mask == all_missing) continue;
    samples.push_back(s);
  }
  for (int c = 0; c < num_fields; ++c) {
    if (outside[c].count == 0) continue;
    outside[c].column = names[c];
    outside[c].range = RangeText(*range_of[c]);
    outside[c].tool = range_of[c]->tool;
    stats.out_of_range.push_back(std::move(outside[c]));
  }
  stats.bad_rows = bad.count();
  stats.first_bad_row = bad.first();
  stats.last_bad_row = bad.last();
  stats.samples = static_cast<int64_t>(samples.size());
  return samples;
}

// The value columns of a stream, named by the mapping, in value order.
void AddValueColumns(const InputMapping& mapping, TableSpec* spec) {
  const StreamInfo& info = GetStreamInfo(spec->stream);
  for (int i = 0; i < info.width; ++i)
    spec->columns.push_back({mapping[info.first_feature + i].column, i});
  spec->mapping = &mapping;
}

const std::string& SpeechFeatureName(int i) { return RawFeatureNames()[feat::kVoicingProb + i]; }

}  // namespace

const std::vector<DocumentedRange>& DocumentedRanges() {
  // OpenFace 2.x, wiki "Output Format": AU intensities "from 0 (not present) to 5 (present at
  // maximum intensity)", AU presence 0 (absent) or 1 (present), `confidence` in [0, 1], `success`
  // a binary value. Mirrored in docs/corpus.md, "Checks".
  static const std::vector<DocumentedRange> kRanges = {
      {StreamId::kOpenFace, "AU*_r", 0, 5, false, "OpenFace"},
      {StreamId::kOpenFace, "AU*_c", 0, 1, true, "OpenFace"},
      {StreamId::kOpenFace, "confidence", 0, 1, false, "OpenFace"},
      {StreamId::kOpenFace, "success", 0, 1, true, "OpenFace"},
  };
  return kRanges;
}

const DocumentedRange* FindDocumentedRange(StreamId stream, std::string_view column) {
  for (const DocumentedRange& r : DocumentedRanges()) {
    if (r.stream != stream) continue;
    const std::string_view pattern = r.pattern;
    const size_t star = pattern.find('*');
    if (star == std::string_view::npos) {
      if (column == pattern) return &r;
      continue;
    }
    const std::string_view head = pattern.substr(0, star), tail = pattern.substr(star + 1);
    if (column.size() > head.size() + tail.size() && column.substr(0, head.size()) == head &&
        column.substr(column.size() - tail.size()) == tail) {
      return &r;
    }
  }
  return nullptr;
}

void OpenSmileMapping::ApplyTo(InputMapping* input) const {
  for (int i = 0; i < 16; ++i) {
    FeatureInput& in = input->at(feat::kVoicingProb + i);
    in.column = entries[i].column;
    in.transform = entries[i].log ? Transform::kLog : Transform::kNone;
    in.divisor = 1.0;
  }
}

OpenSmileMapping OpenSmileMapping::Default() {
  OpenSmileMapping m;
  m.entries[0] = {"voiceProb_sma", false};
  m.entries[1] = {"F0_sma", false};
  m.entries[2] = {"pcm_loudness_sma", false};
  m.entries[3] = {"pcm_LOGenergy_sma", false};
  for (int k = 1; k <= 12; ++k) m.entries[3 + k] = {"mfcc_sma[" + std::to_string(k) + "]", false};
  return m;
}

StatusOr<OpenSmileMapping> OpenSmileMapping::Preset(std::string_view name) {
  OpenSmileMapping m = Default();
  if (name == "default") return m;
  if (name == "compare") {
    m.entries[0] = {"voicingFinalUnclipped_sma", false};
    m.entries[1] = {"F0final_sma", false};
    m.entries[2] = {"audspec_lengthL1norm_sma", false};
    m.entries[3] = {"pcm_RMSenergy_sma", true};
    return m;
  }
  return Status::InvalidArgument("unknown openSMILE mapping preset '" + std::string(name) +
                                 "': expected default or compare (or a JSON file)");
}

StatusOr<OpenSmileMapping> OpenSmileMapping::FromJson(std::string_view json_text,
                                                      const std::string& source) {
  using nlohmann::json;
  json j;
  try {
    j = json::parse(json_text.begin(), json_text.end());
  } catch (const json::parse_error& e) {
    return Status::InvalidArgument(source + ": malformed JSON: " + e.what());
  }
  if (!j.is_object()) {
    return Status::InvalidArgument(source + ": expected a JSON object {\"<feature>\": column}");
  }
  OpenSmileMapping m = Default();
  for (const auto& [key, value] : j.items()) {
    int index = -1;
    for (int i = 0; i < 16; ++i) {
      if (SpeechFeatureName(i) == key) index = i;
    }
    if (index < 0) {
      return Status::InvalidArgument(source + ": key \"" + key +
                                     "\" is not a speech feature: expected voicing_prob, f0, "
                                     "loudness, log_energy or mfcc1..mfcc12");
    }
    Entry entry;
    if (value.is_string()) {
      entry.column = value.get<std::string>();
    } else if (value.is_object()) {
      for (const auto& [k, v] : value.items()) {
        if (k == "column" && v.is_string()) {
          entry.column = v.get<std::string>();
        } else if (k == "transform" && v.is_string() &&
                   (v.get<std::string>() == "log" || v.get<std::string>() == "none")) {
          entry.log = v.get<std::string>() == "log";
        } else {
          return Status::InvalidArgument(source + ": \"" + key + "\"." + k + " = " + v.dump() +
                                         ": expected \"column\": NAME and \"transform\": "
                                         "\"log\" or \"none\"");
        }
      }
    } else {
      return Status::InvalidArgument(source + ": \"" + key + "\" = " + value.dump() +
                                     ": expected a column name or {\"column\": NAME, "
                                     "\"transform\": \"log\"}");
    }
    if (entry.column.empty()) {
      return Status::InvalidArgument(source + ": \"" + key + "\": empty column name");
    }
    m.entries[index] = entry;
  }
  return m;
}

StatusOr<std::vector<Sample>> ParseOpenFaceCsv(std::string_view text, const std::string& source,
                                               StreamFileStats* stats, const InputMapping& mapping,
                                               BadRowPolicy bad_rows, int face,
                                               bool strict_ranges) {
  TableSpec spec;
  spec.bad_rows = bad_rows;
  spec.face = face;
  spec.strict_ranges = strict_ranges;
  spec.stream = StreamId::kOpenFace;
  spec.delim = ',';
  spec.columns = {{"timestamp", kTime}, {"success", kSuccess}, {"face_id", kFaceId, false}};
  // An empty cell is a missing value (a tracker without that output); `nan` stays an error. A
  // tracker without a whole output (no gaze, another AU set) leaves its columns out altogether.
  spec.empty_is_missing = true;
  spec.value_columns_optional = true;
  AddValueColumns(mapping, &spec);
  return ParseTable(text, source, spec, stats);
}

StatusOr<std::vector<Sample>> ParseOpenSmileCsv(std::string_view text, const std::string& source,
                                                const InputMapping& mapping, StreamFileStats* stats,
                                                BadRowPolicy bad_rows) {
  TableSpec spec;
  spec.bad_rows = bad_rows;
  spec.stream = StreamId::kOpenSmile;
  spec.delim = ';';
  spec.columns.push_back({"frameTime", kTime});
  AddValueColumns(mapping, &spec);
  return ParseTable(text, source, spec, stats);
}

StatusOr<std::vector<Sample>> ParseOpenSmileCsv(std::string_view text, const std::string& source,
                                                const OpenSmileMapping& mapping,
                                                StreamFileStats* stats) {
  InputMapping input = InputMapping::Default();
  mapping.ApplyTo(&input);
  return ParseOpenSmileCsv(text, source, input, stats);
}

StatusOr<std::vector<Sample>> ParseRobotCsv(std::string_view text, const std::string& source,
                                            StreamFileStats* stats, const InputMapping& mapping,
                                            BadRowPolicy bad_rows) {
  TableSpec spec;
  spec.bad_rows = bad_rows;
  spec.stream = StreamId::kRobot;
  spec.delim = ',';
  spec.empty_is_missing = true;
  spec.columns = {{"timestamp", kTime}};
  AddValueColumns(mapping, &spec);
  for (int i = 0; i < GetStreamInfo(spec.stream).width; ++i)  // engagement_zone, looking_at_robot
    spec.int_max[i] = RawIntegerMax(GetStreamInfo(spec.stream).first_feature + i);
  return ParseTable(text, source, spec, stats);
}

StatusOr<std::string> ReadWholeFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::IoError("cannot open '" + path + "': " + std::strerror(errno));
  std::string out;
  struct stat st;
  size_t size = 0;
  if (::fstat(fd, &st) == 0 && st.st_size > 0) {
    out.reserve(static_cast<size_t>(st.st_size));
    AdviseHugePages(out.data(), out.capacity());
    out.resize(static_cast<size_t>(st.st_size));
  }
  char probe[4096];  // a read past the expected size: the file may have grown, or fstat lied
  while (true) {
    const bool full = size == out.size();
    const ssize_t n =
        full ? ::read(fd, probe, sizeof(probe)) : ::read(fd, &out[size], out.size() - size);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return Status::IoError("cannot read '" + path + "': " + std::strerror(err));
    }
    if (full) {
      out.append(probe, static_cast<size_t>(n));
    }
    size += static_cast<size_t>(n);
  }
  out.resize(size);
  ::close(fd);
  return out;
}

}  // namespace sed
