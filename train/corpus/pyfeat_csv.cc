#include "sedmon/pyfeat_csv.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "sedmon/csv_lexer.h"

namespace sed {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kWidth = 22;  // the openface stream
// Frames beyond 2^53 are not exact doubles; no video has that many.
constexpr double kMaxFrame = 9007199254740992.0;

// The 16 AUs Py-Feat shares with OpenFace's 17 intensities: Py-Feat column -> openface value index.
struct AuColumn {
  const char* name;
  int value;
};
constexpr AuColumn kAuColumns[] = {{"AU01", 5},  {"AU02", 6},  {"AU04", 7},  {"AU05", 8},
                                   {"AU06", 9},  {"AU07", 10}, {"AU09", 11}, {"AU10", 12},
                                   {"AU12", 13}, {"AU14", 14}, {"AU15", 15}, {"AU17", 16},
                                   {"AU20", 17}, {"AU23", 18}, {"AU25", 19}, {"AU26", 20}};
constexpr int kGazeYawValue = 0, kGazePitchValue = 1, kAu45Value = 21;
constexpr int kYawValue = 2, kPitchValue = 3, kRollValue = 4;

// Header roles.
enum Role : int {
  kFrame,
  kApproxTime,
  kRectX,
  kRectY,
  kRectW,
  kRectH,
  kScore,
  kYaw,
  kPitch,
  kRoll,
  kFirstAu,  // kFirstAu + i: kAuColumns[i]
  kNumRoles = kFirstAu + 16
};

struct RoleSpec {
  const char* name;
  bool required;
};

RoleSpec SpecOf(int role) {
  switch (role) {
    case kFrame:
      return {"frame", true};
    case kApproxTime:
      return {"approx_time", false};
    case kRectX:
      return {"FaceRectX", true};
    case kRectY:
      return {"FaceRectY", true};
    case kRectW:
      return {"FaceRectWidth", true};
    case kRectH:
      return {"FaceRectHeight", true};
    case kScore:
      return {"FaceScore", true};
    case kYaw:
      return {"Yaw", false};
    case kPitch:
      return {"Pitch", false};
    case kRoll:
      return {"Roll", false};
    default:
      return {kAuColumns[role - kFirstAu].name, false};
  }
}

struct FaceRow {
  int line = 0;
  int64_t frame = 0;
  int64_t approx_s = -1;  // approx_time in seconds; -1: no column
  bool face = false;      // FaceScore given
  double x = 0, y = 0, w = 0, h = 0, score = 0;
  std::array<double, kWidth> raw{};  // tool-side values (radians, OpenFace AU scale)
  uint64_t missing = 0;
};

std::string Quote(std::string_view s) {
  constexpr size_t kMaxShown = 40;
  if (s.size() > kMaxShown) return "'" + std::string(s.substr(0, kMaxShown)) + "...'";
  return "'" + std::string(s) + "'";
}

// pandas' to_csv: ',' separated, a field holding a ',' or '"' quoted (Py-Feat's `input`, a file
// path, may be).
constexpr CsvDialect kPandas{',', /*quotes=*/true};

// The first non-blank line's column names, or empty.
std::vector<std::string_view> HeaderNames(std::string_view text, int* line_out) {
  CsvLineReader reader(text);
  std::vector<std::string_view> names;
  std::string_view l;
  while (reader.Next(&l)) {
    if (IsBlankCsvLine(l)) continue;
    if (!SplitCsvLine(l, kPandas, &names)) names.clear();
    break;
  }
  *line_out = reader.line();
  return names;
}

// "mm:ss" (minutes any number of digits, seconds 00-59) -> seconds.
bool ParseMinSec(std::string_view s, int64_t* seconds) {
  const size_t colon = s.find(':');
  if (colon == std::string_view::npos || colon == 0 || colon > 9 || s.size() != colon + 3)
    return false;
  int64_t m = 0;
  for (size_t i = 0; i < colon; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    m = m * 10 + (s[i] - '0');
  }
  if (s[colon + 1] < '0' || s[colon + 1] > '5' || s[colon + 2] < '0' || s[colon + 2] > '9')
    return false;
  *seconds = m * 60 + (s[colon + 1] - '0') * 10 + (s[colon + 2] - '0');
  return true;
}

std::string MinSec(int64_t seconds) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02lld:%02lld", static_cast<long long>(seconds / 60),
                static_cast<long long>(seconds % 60));
  return buf;
}

std::string FormatDouble(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

bool LooksLikePyFeatCsv(std::string_view text) {
  int line = 0;
  bool score = false, au01 = false, au01_r = false;
  for (std::string_view name : HeaderNames(text, &line)) {
    score = score || name == "FaceScore";
    au01 = au01 || name == "AU01";
    au01_r = au01_r || name == "AU01_r";
  }
  return score && au01 && !au01_r;
}

StatusOr<std::vector<Sample>> ParsePyFeatCsv(std::string_view text, const std::string& source,
                                             const PyFeatOptions& options,
                                             StreamFileStats* stats_out, PyFeatFileInfo* info_out,
                                             const InputMapping& mapping) {
  StreamFileStats local_stats;
  StreamFileStats& stats = stats_out ? *stats_out : local_stats;
  stats = StreamFileStats();
  PyFeatFileInfo local_info;
  PyFeatFileInfo& info = info_out ? *info_out : local_info;
  info = PyFeatFileInfo();
  auto error = [&](int line, const std::string& what) {
    return Status::InvalidArgument(source + ":" + std::to_string(line) + ": " + what);
  };
  if (!(options.fps >= 0) || !std::isfinite(options.fps)) {
    return Status::InvalidArgument(source + ": frame rate " + FormatDouble(options.fps) +
                                   ": expected a positive number of frames per second");
  }

  // Header.
  int header_line = 0;
  const std::vector<std::string_view> names = HeaderNames(text, &header_line);
  if (names.empty()) {
    return error(std::max(header_line, 1),
                 "empty file or unreadable header: expected Py-Feat's "
                 "header (frame, FaceRectX, ..., FaceScore, ...)");
  }
  const int num_fields = static_cast<int>(names.size());
  std::array<int, kNumRoles> column;
  column.fill(-1);
  std::vector<int> extra_frames;  // later 'frame' columns (the index to_csv writes): must agree
  for (int role = 0; role < kNumRoles; ++role) {
    const RoleSpec spec = SpecOf(role);
    for (int c = 0; c < num_fields; ++c) {
      if (names[c] != spec.name) continue;
      if (column[role] < 0) {
        column[role] = c;
      } else if (role == kFrame) {
        extra_frames.push_back(c);
      } else {
        return error(header_line, "column '" + std::string(spec.name) +
                                      "' appears twice in the header (fields " +
                                      std::to_string(column[role] + 1) + " and " +
                                      std::to_string(c + 1) + ")");
      }
    }
    if (column[role] < 0 && spec.required) {
      return error(header_line, "missing column '" + std::string(spec.name) + "' in the header (" +
                                    std::to_string(num_fields) +
                                    " columns, separator ','): expected Py-Feat's Detector output");
    }
  }

  // Features missing for the whole file: what Py-Feat never gives, then the columns it lacks.
  const int first = GetStreamInfo(StreamId::kOpenFace).first_feature;
  uint64_t absent = (uint64_t{1} << kGazeYawValue) | (uint64_t{1} << kGazePitchValue) |
                    (uint64_t{1} << kAu45Value);
  stats.used_columns.push_back("frame");
  struct ValueRole {
    int role, value;
  };
  std::vector<ValueRole> value_roles = {
      {kYaw, kYawValue}, {kPitch, kPitchValue}, {kRoll, kRollValue}};
  for (int i = 0; i < 16; ++i) value_roles.push_back({kFirstAu + i, kAuColumns[i].value});
  for (const ValueRole& vr : value_roles) {
    if (column[vr.role] >= 0) {
      stats.used_columns.push_back(SpecOf(vr.role).name);
    } else {
      absent |= uint64_t{1} << vr.value;
      stats.missing_columns.push_back(SpecOf(vr.role).name);
    }
  }
  const uint64_t all_missing = (uint64_t{1} << kWidth) - 1;
  if (absent == all_missing) {
    return error(header_line,
                 "none of Py-Feat's value columns (Pitch, Roll, Yaw, AU01 ... AU26) is in the "
                 "header");
  }
  for (int v = 0; v < kWidth; ++v) {
    if ((absent >> v) & 1) stats.missing_features.push_back(RawFeatureNames()[first + v]);
  }
  if (options.fps == 0 && column[kApproxTime] < 0) {
    return error(header_line,
                 "no frame rate: the file has no 'approx_time' column to derive it from; give "
                 "it (--pyfeat-fps)");
  }

  // Rows.
  std::vector<FaceRow> rows;
  std::vector<std::string_view> fields;
  CsvLineReader reader(text);
  std::string_view line;
  while (reader.line() < header_line && reader.Next(&line)) {
  }
  while (reader.Next(&line)) {
    const int line_no = reader.line();
    if (IsBlankCsvLine(line)) continue;
    if (!SplitCsvLine(line, kPandas, &fields)) {
      return error(line_no, "unterminated or misplaced quote '\"'");
    }
    if (static_cast<int>(fields.size()) != num_fields) {
      return error(line_no, "expected " + std::to_string(num_fields) +
                                " fields (as the header on line " + std::to_string(header_line) +
                                "), found " + std::to_string(fields.size()));
    }
    FaceRow row;
    row.line = line_no;
    row.missing = absent;
    auto field_error = [&](int c, const std::string& expected) {
      const std::string_view f = fields[c];
      return error(line_no, "column '" + std::string(names[c]) + "' (field " +
                                std::to_string(c + 1) + "): expected " + expected + ", found " +
                                (f.empty() ? std::string("an empty field") : Quote(f)));
    };
    // A finite number, or empty when allowed (*present false).
    auto number = [&](int c, double* v, bool* present) -> Status {
      const std::string_view f = fields[c];
      if (f.empty() && present != nullptr) {
        *present = false;
        return Status::Ok();
      }
      if (!ParseCsvNumber(f, v) || !std::isfinite(*v)) return field_error(c, "a finite number");
      if (present != nullptr) *present = true;
      return Status::Ok();
    };

    double frame = 0;
    SED_RETURN_IF_ERROR(number(column[kFrame], &frame, nullptr));
    if (frame < 0 || frame != std::floor(frame) || frame > kMaxFrame) {
      return field_error(column[kFrame], "a frame number (an integer >= 0)");
    }
    row.frame = static_cast<int64_t>(frame);
    for (int c : extra_frames) {
      double again = 0;
      if (!ParseCsvNumber(fields[c], &again) || again != frame) {
        return field_error(c, "the frame of field " + std::to_string(column[kFrame] + 1) + " (" +
                                  std::string(fields[column[kFrame]]) + ")");
      }
    }
    if (column[kApproxTime] >= 0 && !ParseMinSec(fields[column[kApproxTime]], &row.approx_s)) {
      return field_error(column[kApproxTime], "a time mm:ss");
    }
    SED_RETURN_IF_ERROR(number(column[kScore], &row.score, &row.face));
    if (row.face) {
      if (row.score < 0 || row.score > 1) return field_error(column[kScore], "a score in [0, 1]");
      double* rect[4] = {&row.x, &row.y, &row.w, &row.h};
      for (int k = 0; k < 4; ++k) {
        const int c = column[kRectX + k];
        if (fields[c].empty()) {
          return field_error(c, "a number (FaceScore is given, so is the face's rectangle)");
        }
        SED_RETURN_IF_ERROR(number(c, rect[k], nullptr));
      }
      if (!(row.w > 0)) return field_error(column[kRectW], "a width > 0");
      if (!(row.h > 0)) return field_error(column[kRectH], "a height > 0");
      for (const ValueRole& vr : value_roles) {
        const int c = column[vr.role];
        if (c < 0) continue;
        double v = 0;
        bool present = false;
        SED_RETURN_IF_ERROR(number(c, &v, &present));
        if (!present) {
          row.missing |= uint64_t{1} << vr.value;
          continue;
        }
        if (vr.role >= kFirstAu) {
          if (v < 0 || v > 1) return field_error(c, "a probability in [0, 1]");
          row.raw[vr.value] = kOpenFaceAuScale * v;
        } else {
          const double sign = vr.role == kYaw     ? kYawSign
                              : vr.role == kPitch ? kPitchSign
                                                  : kRollSign;
          row.raw[vr.value] = sign * v * (kPi / 180.0);
        }
      }
    }
    if (!rows.empty() && row.frame < rows.back().frame) {
      return field_error(column[kFrame], "a frame >= the previous row's " +
                                             std::to_string(rows.back().frame) +
                                             " (frames must not decrease)");
    }
    rows.push_back(row);
  }
  stats.rows = static_cast<int64_t>(rows.size());

  // Frame rate.
  if (options.fps > 0) {
    info.fps = options.fps;
    for (const FaceRow& r : rows) {
      if (r.approx_s < 0) continue;
      const double t = static_cast<double>(r.frame) / options.fps;
      const double tolerance = 1e-9 * std::max(1.0, t);
      if (t < static_cast<double>(r.approx_s) - tolerance ||
          t >= static_cast<double>(r.approx_s + 1) + tolerance) {
        return error(r.line, "column 'approx_time': " + MinSec(r.approx_s) + ", but frame " +
                                 std::to_string(r.frame) + " at " + FormatDouble(options.fps) +
                                 " fps is " + FormatDouble(t) +
                                 " s: the given frame rate does not fit this file");
      }
    }
  } else {
    // Each row says approx_s <= frame / fps < approx_s + 1.
    double low = 0, high = std::numeric_limits<double>::infinity();
    int low_line = 0, high_line = 0;
    for (const FaceRow& r : rows) {
      const double f = static_cast<double>(r.frame);
      if (r.frame == 0 && r.approx_s > 0) {
        return error(r.line,
                     "column 'approx_time': frame 0 is at 00:00, found " + MinSec(r.approx_s));
      }
      if (r.approx_s > 0 && f / static_cast<double>(r.approx_s) < high) {
        high = f / static_cast<double>(r.approx_s);
        high_line = r.line;
      }
      if (f / static_cast<double>(r.approx_s + 1) > low) {
        low = f / static_cast<double>(r.approx_s + 1);
        low_line = r.line;
      }
      if (!(low < high)) {
        return error(r.line, "column 'approx_time': no frame rate fits both this row and line " +
                                 std::to_string(r.line == low_line ? high_line : low_line) +
                                 " (frame / fps must fall in the second approx_time names)");
      }
    }
    if (rows.empty()) {
      info.fps = 0;  // no row: no sample, nothing to time
    } else if (high_line == 0 || (high - low) / high > kMaxFpsUncertainty) {
      return error(header_line, "cannot derive the frame rate from approx_time: frames " +
                                    std::to_string(rows.front().frame) + " ... " +
                                    std::to_string(rows.back().frame) + " fit any rate in (" +
                                    FormatDouble(low) + ", " + FormatDouble(high) +
                                    "] fps (more than 2 % of doubt); give it (--pyfeat-fps)");
    } else {
      info.fps = high;
    }
    info.fps_from_approx_time = true;
    info.fps_low = low;
    info.fps_high = high;
  }

  // One face per frame.
  std::vector<Sample> samples;
  struct Track {
    bool active = false;
    double cx = 0, cy = 0, size = 0, t = 0;
  } track;
  for (size_t b = 0; b < rows.size();) {
    size_t e = b;
    while (e < rows.size() && rows[e].frame == rows[b].frame) ++e;
    ++info.frames;
    const double t = static_cast<double>(rows[b].frame) / info.fps;
    if (!(t <= kMaxTimestampSeconds)) {
      return error(rows[b].line, "column 'frame': frame " + std::to_string(rows[b].frame) + " at " +
                                     FormatDouble(info.fps) + " fps is beyond " +
                                     FormatDouble(kMaxTimestampSeconds) + " s");
    }
    if (track.active && t - track.t > kTrackLostSeconds) track.active = false;
    const FaceRow* kept = nullptr;
    double best = 0;
    int candidates = 0;
    for (size_t i = b; i < e; ++i) {
      const FaceRow& r = rows[i];
      if (!r.face || r.score < kPyFeatMinFaceScore) {
        ++stats.rows_no_face;
        continue;
      }
      ++candidates;
      const double size = std::sqrt(r.w * r.h);
      if (!track.active) {
        // Largest face; ties: the higher score, then the first row.
        if (kept == nullptr || size > best || (size == best && r.score > kept->score)) {
          kept = &r;
          best = size;
        }
        continue;
      }
      const double d = std::hypot(r.x + r.w / 2 - track.cx, r.y + r.h / 2 - track.cy);
      const double ratio = std::max(size, track.size) / std::min(size, track.size);
      if (d > kMaxCentreShift * track.size || ratio > kMaxSizeRatio) continue;
      if (kept == nullptr || d < best || (d == best && r.score > kept->score)) {
        kept = &r;
        best = d;
      }
    }
    stats.rows_other_face += candidates - (kept != nullptr ? 1 : 0);
    if (kept != nullptr) {
      if (!track.active) ++info.track_starts;
      track = {true, kept->x + kept->w / 2, kept->y + kept->h / 2, std::sqrt(kept->w * kept->h), t};
      info.kept.push_back(
          {kept->frame, kept->line, kept->x, kept->y, kept->w, kept->h, kept->score});
      if (kept->missing != all_missing) {
        Sample s;
        s.stream = StreamId::kOpenFace;
        s.t = t;
        s.missing_mask = kept->missing;
        for (int v = 0; v < kWidth; ++v) {
          if ((kept->missing >> v) & 1) continue;
          const float raw = static_cast<float>(kept->raw[v]);
          const float x = std::isfinite(raw) ? mapping.ToModel(first + v, raw) : raw;
          if (!std::isfinite(x)) {
            return error(kept->line, "the value of " + RawFeatureNames()[first + v] +
                                         (std::isfinite(raw) ? " gives a non-finite model input"
                                                             : " does not fit a float"));
          }
          s.values[v] = x;
        }
        samples.push_back(s);
      }
    }
    b = e;
  }
  stats.samples = static_cast<int64_t>(samples.size());
  return samples;
}

}  // namespace sed
