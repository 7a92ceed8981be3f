#include "sedmon/stream_csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace sed {
namespace {

using ::testing::HasSubstr;

const std::string kFixtures = std::string(SED_FIXTURES_DIR) + "/";
const std::string kDataDir = std::string(SED_TEST_DATA_DIR) + "/csv/";

std::string Read(const std::string& path) {
  StatusOr<std::string> text = ReadWholeFile(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  return text.ok() ? *text : std::string();
}

std::vector<std::string> Split(const std::string& line, char delim) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string field;
  while (std::getline(ss, field, delim)) {
    const size_t b = field.find_first_not_of(' ');
    out.push_back(b == std::string::npos ? "" : field.substr(b));
  }
  return out;
}

// The value of column `name` on data row `row` (0-based) of a delimited text, as a double.
double Cell(const std::string& text, char delim, int row, const std::string& name) {
  std::stringstream ss(text);
  std::string header, line;
  std::getline(ss, header);
  for (int r = 0; r <= row; ++r) std::getline(ss, line);
  const auto names = Split(header, delim);
  const auto cells = Split(line, delim);
  for (size_t c = 0; c < names.size(); ++c) {
    if (names[c] == name) return std::stod(cells.at(c));
  }
  ADD_FAILURE() << "no column " << name;
  return NAN;
}

int CountLines(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

const char* kAus[] = {"AU01_r", "AU02_r", "AU04_r", "AU05_r", "AU06_r", "AU07_r",
                      "AU09_r", "AU10_r", "AU12_r", "AU14_r", "AU15_r", "AU17_r",
                      "AU20_r", "AU23_r", "AU25_r", "AU26_r", "AU45_r"};

void ExpectOpenFaceRow(const Sample& s, const std::string& text, int row) {
  EXPECT_EQ(s.stream, StreamId::kOpenFace);
  EXPECT_EQ(s.missing_mask, 0u);
  EXPECT_DOUBLE_EQ(s.t, Cell(text, ',', row, "timestamp"));
  const char* pose[] = {"gaze_angle_x", "gaze_angle_y", "pose_Ry", "pose_Rx", "pose_Rz"};
  for (int i = 0; i < 5; ++i) {
    EXPECT_FLOAT_EQ(s.values[i], static_cast<float>(Cell(text, ',', row, pose[i]))) << pose[i];
  }
  for (int i = 0; i < 17; ++i) {
    EXPECT_FLOAT_EQ(s.values[5 + i], static_cast<float>(Cell(text, ',', row, kAus[i]) / 5.0))
        << kAus[i];
  }
}

TEST(StreamCsvTest, RealOpenFaceFile) {
  const std::string text = Read(kFixtures + "openface_2x_sample.csv");
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(text, "openface.csv", &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  // 301 lines: the header and 300 rows, all of face 0 with success 1 (checked with awk).
  EXPECT_EQ(CountLines(text), 301);
  EXPECT_EQ(stats.rows, 300);
  EXPECT_EQ(stats.rows_no_face, 0);
  EXPECT_EQ(stats.rows_other_face, 0);
  EXPECT_EQ(stats.samples, 300);
  ASSERT_EQ(samples->size(), 300u);
  // What OpenFace wrote lies inside its documented ranges (AU*_r, AU*_c, confidence, success).
  EXPECT_TRUE(stats.out_of_range.empty()) << stats.out_of_range[0].column;
  EXPECT_EQ(stats.used_columns.size(), 3u + 22u);
  EXPECT_EQ(stats.used_columns[0], "timestamp");
  // First row, from the text: 0.000, gaze 0.132 0.308, pose R 0.171 -0.039 -0.146, AU01_r 0.05.
  const Sample& first = (*samples)[0];
  EXPECT_DOUBLE_EQ(first.t, 0.0);
  EXPECT_FLOAT_EQ(first.values[0], 0.132f);
  EXPECT_FLOAT_EQ(first.values[1], 0.308f);
  EXPECT_FLOAT_EQ(first.values[2], -0.039f);  // head_yaw <- pose_Ry
  EXPECT_FLOAT_EQ(first.values[3], 0.171f);   // head_pitch <- pose_Rx
  EXPECT_FLOAT_EQ(first.values[4], -0.146f);  // head_roll <- pose_Rz
  EXPECT_FLOAT_EQ(first.values[5], 0.05f / 5);
  ExpectOpenFaceRow(first, text, 0);
  ExpectOpenFaceRow((*samples)[299], text, 299);
  for (size_t i = 1; i < samples->size(); ++i) EXPECT_LE((*samples)[i - 1].t, (*samples)[i].t);
}

TEST(StreamCsvTest, RealOpenSmileCompareFile) {
  const std::string text = Read(kFixtures + "opensmile_compare_lld_sample.csv");
  StatusOr<OpenSmileMapping> mapping = OpenSmileMapping::Preset("compare");
  ASSERT_TRUE(mapping.ok());
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples =
      ParseOpenSmileCsv(text, "opensmile.csv", *mapping, &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, CountLines(text) - 1);
  EXPECT_EQ(stats.rows, 46);
  ASSERT_EQ(samples->size(), 46u);
  const Sample& s = (*samples)[0];
  EXPECT_EQ(s.stream, StreamId::kOpenSmile);
  EXPECT_EQ(s.missing_mask, 0u);
  EXPECT_DOUBLE_EQ(s.t, 0.0);
  // 'unknown';0.000000;6.820010e+01;7.585289e-01;...;3.612784e-01;...;1.337982e-02;...
  EXPECT_FLOAT_EQ(s.values[0], 7.585289e-01f);
  EXPECT_FLOAT_EQ(s.values[1], 6.820010e+01f);
  EXPECT_FLOAT_EQ(s.values[2], 3.612784e-01f);
  EXPECT_FLOAT_EQ(s.values[3], static_cast<float>(std::log(1.337982e-02)));
  for (int k = 1; k <= 12; ++k) {
    const std::string col = "mfcc_sma[" + std::to_string(k) + "]";
    EXPECT_FLOAT_EQ(s.values[3 + k], static_cast<float>(Cell(text, ';', 0, col))) << col;
  }
  EXPECT_NEAR((*samples)[45].t, Cell(text, ';', 45, "frameTime"), 1e-12);
  // The default mapping does not fit ComParE columns: the error says which one is missing.
  samples = ParseOpenSmileCsv(text, "opensmile.csv", OpenSmileMapping::Default(), nullptr);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(),
              HasSubstr("opensmile.csv:1: missing column 'voiceProb_sma'"));
}

// A tracker that leaves a cell empty (no gaze estimate, say) gives a missing value, not an error;
// a row with every value empty is no sample; `nan` stays an error with its message.
TEST(StreamCsvTest, OpenFaceEmptyCellsAreMissingValues) {
  const std::string text = Read(kDataDir + "openface_small.csv");
  const auto header_end = text.find('\n') + 1;
  const std::string header = text.substr(0, header_end);
  std::string row = text.substr(header_end, text.find('\n', header_end) + 1 - header_end);
  // Field 6 is gaze_angle_x (", 0.100"): empty it.
  const std::string with_gap = header + std::string(row).replace(row.find(", 0.100"), 7, ", ");
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(with_gap, "gap.csv", nullptr);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  ASSERT_EQ(samples->size(), 1u);
  EXPECT_EQ((*samples)[0].missing_mask, 1u);  // value 0: gaze_yaw
  EXPECT_FLOAT_EQ((*samples)[0].values[1], -0.2f);
  const std::string with_nan = header + std::string(row).replace(row.find(", 0.100"), 7, ", nan");
  samples = ParseOpenFaceCsv(with_nan, "nan.csv", nullptr);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(),
              HasSubstr("nan.csv:2: column 'gaze_angle_x' (field 6): expected a finite number"));
}

// `text` without the columns named in `drop` (header and every row), fields rejoined by ", ".
std::string DropColumns(const std::string& text, const std::vector<std::string>& drop) {
  std::stringstream in(text);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = Split(line, ',');
    if (keep.empty()) {
      for (const std::string& name : fields)
        keep.push_back(std::find(drop.begin(), drop.end(), name) == drop.end());
    }
    std::string joined;
    for (size_t c = 0; c < fields.size(); ++c) {
      if (keep.at(c)) joined += (joined.empty() ? "" : ", ") + fields[c];
    }
    out += joined + "\n";
  }
  return out;
}

// Another tracker, or OpenFace run without gaze: the value columns it lacks are missing for the
// whole file and listed; timestamp and success stay required.
TEST(StreamCsvTest, OpenFaceMissingValueColumnsAreMissingFeatures) {
  const std::string text = Read(kDataDir + "openface_small.csv");
  const std::string no_gaze = DropColumns(text, {"gaze_angle_x", "gaze_angle_y"});
  ASSERT_EQ(no_gaze.find("gaze_angle"), std::string::npos);
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(no_gaze, "of.csv", &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.missing_columns, (std::vector<std::string>{"gaze_angle_x", "gaze_angle_y"}));
  EXPECT_EQ(stats.missing_features, (std::vector<std::string>{"gaze_yaw", "gaze_pitch"}));
  EXPECT_EQ(stats.rows_no_face, 1);
  EXPECT_EQ(stats.rows_other_face, 1);
  ASSERT_EQ(samples->size(), 2u);
  for (const Sample& s : *samples) EXPECT_EQ(s.missing_mask, 0b11u);
  // Row 0 from the text: pose_Ry -0.300, pose_Rx 0.050, AU01_r 0.00, AU45_r 4.00.
  EXPECT_FLOAT_EQ((*samples)[0].values[2], -0.3f);
  EXPECT_FLOAT_EQ((*samples)[0].values[3], 0.05f);
  EXPECT_FLOAT_EQ((*samples)[0].values[21], 4.0f / 5);
  // The full file lists nothing.
  ASSERT_TRUE(ParseOpenFaceCsv(text, "of.csv", &stats).ok());
  EXPECT_TRUE(stats.missing_columns.empty());
  EXPECT_TRUE(stats.missing_features.empty());

  std::vector<std::string> all_values = {"gaze_angle_x", "gaze_angle_y", "pose_Rx", "pose_Ry",
                                         "pose_Rz"};
  for (const char* au : kAus) all_values.push_back(au);
  samples = ParseOpenFaceCsv(DropColumns(text, all_values), "none.csv", nullptr);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(),
              HasSubstr("none.csv:1: none of the 22 value columns (gaze_angle_x ... AU45_r)"));
  for (const char* required : {"timestamp", "success"}) {
    samples = ParseOpenFaceCsv(DropColumns(text, {required}), "req.csv", nullptr);
    ASSERT_FALSE(samples.ok()) << required;
    EXPECT_THAT(samples.status().message(),
                HasSubstr("req.csv:1: missing column '" + std::string(required) + "'"));
  }
}

TEST(StreamCsvTest, SmallOpenFaceSkipsFailedAndOtherFaces) {
  const std::string text = Read(kDataDir + "openface_small.csv");
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(text, "of.csv", &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, 4);
  EXPECT_EQ(stats.rows_no_face, 1);     // row 2: success 0
  EXPECT_EQ(stats.rows_other_face, 1);  // row 3: face_id 1
  EXPECT_EQ(stats.samples, 2);
  ASSERT_EQ(samples->size(), 2u);
  ExpectOpenFaceRow((*samples)[0], text, 0);
  ExpectOpenFaceRow((*samples)[1], text, 3);
}

// sedmon/face_rows.h: face 1's rows are the samples, face 0's are another face's; success 0 stays
// no face (row 2 is face 0's, so it is no sample of face 1 and counted as no face).
TEST(StreamCsvTest, SmallOpenFaceReadsTheFaceAskedFor) {
  const std::string text = Read(kDataDir + "openface_small.csv");
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(
      text, "of.csv", &stats, InputMapping::Default(), BadRowPolicy::kFail, /*face=*/1);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, 4);
  EXPECT_EQ(stats.rows_no_face, 1);
  EXPECT_EQ(stats.rows_other_face, 2);  // rows 1 and 4: face 0
  ASSERT_EQ(samples->size(), 1u);
  ExpectOpenFaceRow((*samples)[0], text, 2);
  samples = ParseOpenFaceCsv(text, "of.csv", &stats, InputMapping::Default(), BadRowPolicy::kFail,
                             /*face=*/2);
  ASSERT_TRUE(samples.ok());
  EXPECT_TRUE(samples->empty());
}

TEST(StreamCsvTest, SmallOpenSmileDefaultMapping) {
  const std::string text = Read(kDataDir + "opensmile_small.csv");
  StatusOr<std::vector<Sample>> samples =
      ParseOpenSmileCsv(text, "os.csv", OpenSmileMapping::Default(), nullptr);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  ASSERT_EQ(samples->size(), 3u);
  const Sample& s = (*samples)[1];
  EXPECT_DOUBLE_EQ(s.t, 0.01);
  EXPECT_FLOAT_EQ(s.values[0], 0.6f);    // voiceProb_sma
  EXPECT_FLOAT_EQ(s.values[1], 121.0f);  // F0_sma
  EXPECT_FLOAT_EQ(s.values[2], 0.25f);   // pcm_loudness_sma
  EXPECT_FLOAT_EQ(s.values[3], -7.5f);   // pcm_LOGenergy_sma, no transform
  EXPECT_FLOAT_EQ(s.values[4], 0.5f);    // mfcc_sma[1] (not [0])
  EXPECT_FLOAT_EQ(s.values[15], 17.0f);  // mfcc_sma[12]
}

TEST(StreamCsvTest, SmallRobotMissingCellsAndEmptyRows) {
  const std::string text = Read(kDataDir + "robot_small.csv");
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseRobotCsv(text, "robot.csv", &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, 4);
  ASSERT_EQ(samples->size(), 3u);  // the row with every value empty is no sample
  const Sample& a = (*samples)[0];
  EXPECT_EQ(a.stream, StreamId::kRobot);
  EXPECT_EQ(a.missing_mask, 0u);
  const float expect[] = {1.20f, 1.10f, 0.9f, -0.1f, 0.2f, 1.0f, 1.0f};
  for (int i = 0; i < 7; ++i) EXPECT_FLOAT_EQ(a.values[i], expect[i]) << i;
  const Sample& b = (*samples)[1];
  EXPECT_DOUBLE_EQ(b.t, 0.1);
  EXPECT_EQ(b.missing_mask, 0b1011110u);  // face_distance, head x/y/z, looking_at_robot
  EXPECT_FLOAT_EQ(b.values[0], 1.25f);
  EXPECT_FLOAT_EQ(b.values[5], 1.0f);
  EXPECT_DOUBLE_EQ((*samples)[2].t, 0.3);
}

TEST(StreamCsvTest, CrlfBomNoFinalNewlineBlankLinesAndColumnOrder) {
  const std::string plain = Read(kDataDir + "robot_small.csv");
  StatusOr<std::vector<Sample>> want = ParseRobotCsv(plain, "r.csv", nullptr);
  ASSERT_TRUE(want.ok());
  std::string crlf;
  for (char c : plain) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  const std::vector<std::string> variants = {crlf,
                                             "\xEF\xBB\xBF" + plain,
                                             plain.substr(0, plain.size() - 1),
                                             "\xEF\xBB\xBF" + crlf.substr(0, crlf.size() - 2),
                                             plain + "\n\n",
                                             "\n" + plain};
  for (const std::string& v : variants) {
    StatusOr<std::vector<Sample>> got = ParseRobotCsv(v, "r.csv", nullptr);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    ASSERT_EQ(got->size(), want->size());
    for (size_t i = 0; i < got->size(); ++i) {
      EXPECT_EQ((*got)[i].t, (*want)[i].t);
      EXPECT_EQ((*got)[i].values, (*want)[i].values);
      EXPECT_EQ((*got)[i].missing_mask, (*want)[i].missing_mask);
    }
  }
  // Columns are found by name: a reordered file with an extra column gives the same samples.
  const std::string reordered =
      "looking_at_robot,extra,engagement_zone,head_z,head_y,head_x,face_distance,sonar_front,"
      "timestamp\n1,x,1,0.2,-0.1,0.9,1.10,1.20,0.0\n";
  StatusOr<std::vector<Sample>> got = ParseRobotCsv(reordered, "r.csv", nullptr);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ASSERT_EQ(got->size(), 1u);
  EXPECT_EQ((*got)[0].values, (*want)[0].values);
}

TEST(StreamCsvTest, HeaderOnlyGivesNoSamples) {
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> got = ParseRobotCsv(
      "timestamp,sonar_front,face_distance,head_x,head_y,head_z,engagement_zone,looking_at_robot",
      "r.csv", &stats);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_TRUE(got->empty());
  EXPECT_EQ(stats.rows, 0);
}

struct BadFile {
  const char* file;
  char kind;  // 'r' robot, 'f' OpenFace, 's' openSMILE (default mapping)
  const char* where;
  const char* message;
};

class StreamCsvErrorTest : public ::testing::TestWithParam<BadFile> {};

TEST_P(StreamCsvErrorTest, NamesFileLineColumnAndText) {
  const BadFile& c = GetParam();
  const std::string text = Read(kDataDir + c.file);
  StatusOr<std::vector<Sample>> got =
      c.kind == 'r'   ? ParseRobotCsv(text, c.file, nullptr)
      : c.kind == 'f' ? ParseOpenFaceCsv(text, c.file, nullptr)
                      : ParseOpenSmileCsv(text, c.file, OpenSmileMapping::Default(), nullptr);
  ASSERT_FALSE(got.ok()) << c.file;
  EXPECT_EQ(got.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(got.status().message(), HasSubstr(std::string(c.file) + ":" + c.where + ": "));
  EXPECT_THAT(got.status().message(), HasSubstr(c.message));
}

// sed_stream's rule (sedmon/bad_rows.h, predict --skip-bad-rows): a bad row is dropped whole and
// counted, as if it were not in the file; the next row's time is checked against the last good one.
// A bad header stays an error.
TEST_P(StreamCsvErrorTest, UnderSkipABadRowIsDroppedAsIfItWereNotThere) {
  const BadFile& c = GetParam();
  const std::string text = Read(kDataDir + c.file);
  auto parse = [&](const std::string& t, BadRowPolicy policy, StreamFileStats* stats) {
    const InputMapping m = InputMapping::Default();
    return c.kind == 'r'   ? ParseRobotCsv(t, c.file, stats, m, policy)
           : c.kind == 'f' ? ParseOpenFaceCsv(t, c.file, stats, m, policy)
                           : ParseOpenSmileCsv(t, c.file, m, stats, policy);
  };
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> got = parse(text, BadRowPolicy::kSkip, &stats);
  if (std::string(c.where) == "1") {  // the header (or an empty file)
    ASSERT_FALSE(got.ok());
    return;
  }
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(stats.bad_rows, 1);
  EXPECT_THAT(stats.first_bad_row, HasSubstr(std::string(c.file) + ":" + c.where + ": "));
  EXPECT_THAT(stats.first_bad_row, HasSubstr(c.message));
  EXPECT_EQ(stats.last_bad_row, stats.first_bad_row);
  // The file without that line, read strictly: the same samples, the same rows.
  std::string without;
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (n != std::stoi(c.where)) without += line + "\n";
  }
  StreamFileStats clean_stats;
  StatusOr<std::vector<Sample>> clean = parse(without, BadRowPolicy::kFail, &clean_stats);
  ASSERT_TRUE(clean.ok()) << clean.status().ToString();
  ASSERT_EQ(got->size(), clean->size());
  for (size_t i = 0; i < got->size(); ++i) {
    EXPECT_EQ((*got)[i].t, (*clean)[i].t);
    EXPECT_EQ((*got)[i].values, (*clean)[i].values);
    EXPECT_EQ((*got)[i].missing_mask, (*clean)[i].missing_mask);
  }
  EXPECT_EQ(stats.rows, clean_stats.rows);
}

INSTANTIATE_TEST_SUITE_P(
    Files, StreamCsvErrorTest,
    ::testing::Values(
        BadFile{"robot_bad_nan.csv", 'r', "3",
                "column 'sonar_front' (field 2): expected a finite number, found 'nan'"},
        BadFile{"robot_bad_inf.csv", 'r', "3",
                "column 'head_x' (field 4): expected a finite number, found '-inf'"},
        BadFile{"robot_bad_number.csv", 'r', "4",
                "column 'face_distance' (field 3): expected a number, found '1.2.3'"},
        BadFile{"robot_bad_fields_short.csv", 'r', "3",
                "expected 8 fields (as the header on line 1), found 7"},
        BadFile{"robot_bad_fields_long.csv", 'r', "3",
                "expected 8 fields (as the header on line 1), found 9"},
        BadFile{"robot_bad_time_decreases.csv", 'r', "3",
                "column 'timestamp': timestamp 0.400000 is before the previous row's 0.500000"},
        BadFile{"robot_bad_missing_column.csv", 'r', "1", "missing column 'head_z'"},
        BadFile{"robot_bad_zone.csv", 'r', "3",
                "column 'engagement_zone': expected an integer 0..3, found '4'"},
        BadFile{"robot_bad_looking.csv", 'r', "3",
                "column 'looking_at_robot': expected an integer 0..1, found '0.5'"},
        BadFile{"robot_bad_empty_timestamp.csv", 'r', "3",
                "column 'timestamp' (field 1): expected a number, found an empty field"},
        BadFile{"robot_bad_duplicate_column.csv", 'r', "1", "column 'sonar_front' appears twice"},
        BadFile{"robot_bad_empty_file.csv", 'r', "1", "empty file: expected a header line"},
        BadFile{"openface_bad_text.csv", 'f', "3",
                "column 'AU02_r' (field 15): expected a number, found 'abc'"},
        BadFile{"opensmile_bad_missing_column.csv", 's', "1",
                "missing column 'F0_sma' in the header (20 columns, separator ';')"},
        BadFile{"opensmile_bad_empty_cell.csv", 's', "4",
                "column 'F0_sma' (field 5): expected a number, found an empty field"}),
    [](const ::testing::TestParamInfo<BadFile>& info) {
      std::string name = info.param.file;
      return name.substr(0, name.size() - 4);
    });

// Timestamps are doubles: every format the tools write must parse to exactly what strtod gives.
TEST(StreamCsvTest, NumbersAreExactlyRounded) {
  std::mt19937_64 rng(7);
  std::vector<std::string> texts;
  const char* formats[] = {"%.17g", "%.6f", "%e", "%.3f", "%.9e", "%.1f", "%.20f", "%g"};
  for (int i = 0; i < 20000; ++i) {
    const double x = std::ldexp(static_cast<double>(rng() >> 11), -53) *
                     std::pow(10.0, static_cast<int>(rng() % 12) - 4);
    char buf[64];
    std::snprintf(buf, sizeof(buf), formats[i % 8], x);
    texts.push_back(buf);
  }
  texts.insert(texts.end(), {"0", "-0", "1.", ".5", "+2.5", "1E3", "9007199254740993",
                             "123456789012345678901234", "4.9e-324", "1.7976931348623157e308",
                             "0.1e-30", "7.585289e-01"});
  std::sort(texts.begin(), texts.end(), [](const std::string& a, const std::string& b) {
    return std::strtod(a.c_str(), nullptr) < std::strtod(b.c_str(), nullptr);
  });
  std::string csv =
      "timestamp,sonar_front,face_distance,head_x,head_y,head_z,engagement_zone,"
      "looking_at_robot\n";
  for (const std::string& t : texts) csv += t + ",1,,,,,,\n";
  StatusOr<std::vector<Sample>> got = ParseRobotCsv(csv, "r.csv", nullptr);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ASSERT_EQ(got->size(), texts.size());
  for (size_t i = 0; i < texts.size(); ++i) {
    ASSERT_EQ((*got)[i].t, std::strtod(texts[i].c_str(), nullptr)) << texts[i];
  }
}

TEST(StreamCsvTest, NonFiniteFloatIsAnError) {
  StatusOr<std::vector<Sample>> got = ParseRobotCsv(
      "timestamp,sonar_front,face_distance,head_x,head_y,head_z,engagement_zone,looking_at_robot\n"
      "0,1e300,1,1,1,1,1,1\n",
      "r.csv", nullptr);
  ASSERT_FALSE(got.ok());
  EXPECT_THAT(got.status().message(),
              HasSubstr("r.csv:2: column 'sonar_front': '1e300' does not fit a float"));
}

// Every prefix of a valid file is either an error naming the file or a list of samples that is a
// prefix of the full file's samples (the last one may hold a truncated number).
void CheckPrefixes(const std::string& file,
                   const std::function<StatusOr<std::vector<Sample>>(std::string_view)>& parse) {
  const std::string text = Read(kDataDir + file);
  StatusOr<std::vector<Sample>> full = parse(text);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  int ok = 0;
  for (size_t n = 0; n < text.size(); ++n) {
    StatusOr<std::vector<Sample>> got = parse(std::string_view(text.data(), n));
    if (!got.ok()) {
      EXPECT_THAT(got.status().message(), HasSubstr(file + ":")) << n;
      continue;
    }
    ++ok;
    ASSERT_LE(got->size(), full->size()) << n;
    for (size_t i = 0; i + 1 < got->size(); ++i) {
      EXPECT_EQ((*got)[i].values, (*full)[i].values) << n;
    }
  }
  EXPECT_GT(ok, 0) << file;
}

TEST(StreamCsvTest, EveryTruncatedPrefix) {
  CheckPrefixes("robot_small.csv",
                [](std::string_view t) { return ParseRobotCsv(t, "robot_small.csv", nullptr); });
  CheckPrefixes("openface_small.csv", [](std::string_view t) {
    return ParseOpenFaceCsv(t, "openface_small.csv", nullptr);
  });
  CheckPrefixes("opensmile_small.csv", [](std::string_view t) {
    return ParseOpenSmileCsv(t, "opensmile_small.csv", OpenSmileMapping::Default(), nullptr);
  });
}

TEST(OpenSmileMappingTest, PresetsAndJson) {
  const OpenSmileMapping d = OpenSmileMapping::Default();
  EXPECT_EQ(d.entries[0].column, "voiceProb_sma");
  EXPECT_EQ(d.entries[15].column, "mfcc_sma[12]");
  StatusOr<OpenSmileMapping> c = OpenSmileMapping::Preset("compare");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->entries[3].column, "pcm_RMSenergy_sma");
  EXPECT_TRUE(c->entries[3].log);
  EXPECT_FALSE(OpenSmileMapping::Preset("egemaps").ok());

  StatusOr<OpenSmileMapping> j = OpenSmileMapping::FromJson(
      R"({"f0": "F0final_sma", "log_energy": {"column": "pcm_RMSenergy_sma", "transform": "log"},
          "mfcc12": {"column": "mfcc_sma[13]"}})",
      "map.json");
  ASSERT_TRUE(j.ok()) << j.status().ToString();
  EXPECT_EQ(j->entries[0].column, "voiceProb_sma");  // default kept
  EXPECT_EQ(j->entries[1].column, "F0final_sma");
  EXPECT_FALSE(j->entries[1].log);
  EXPECT_EQ(j->entries[3].column, "pcm_RMSenergy_sma");
  EXPECT_TRUE(j->entries[3].log);
  EXPECT_EQ(j->entries[15].column, "mfcc_sma[13]");

  auto error_of = [](const char* json) {
    StatusOr<OpenSmileMapping> m = OpenSmileMapping::FromJson(json, "map.json");
    EXPECT_FALSE(m.ok()) << json;
    return m.ok() ? std::string() : m.status().message();
  };
  EXPECT_THAT(error_of(R"({"pitch": "F0_sma"})"),
              HasSubstr("map.json: key \"pitch\" is not a speech feature"));
  EXPECT_THAT(error_of(R"({"f0": 3})"), HasSubstr("\"f0\" = 3: expected a column name"));
  EXPECT_THAT(error_of(R"({"f0": {"column": "x", "transform": "sqrt"}})"),
              HasSubstr("\"f0\".transform"));
  EXPECT_THAT(error_of(R"({"f0": {"transform": "log"}})"), HasSubstr("\"f0\": empty column name"));
  EXPECT_THAT(error_of(R"({"f0": )"), HasSubstr("map.json: malformed JSON"));
  EXPECT_THAT(error_of(R"(["f0"])"), HasSubstr("expected a JSON object"));
}

TEST(StreamCsvTest, LogTransformFloorsAtTinyValues) {
  OpenSmileMapping m = OpenSmileMapping::Default();
  m.entries[3].log = true;
  std::string text = Read(kDataDir + "opensmile_small.csv");
  // pcm_LOGenergy_sma is negative here: ln(max(x, 1e-10)).
  StatusOr<std::vector<Sample>> got = ParseOpenSmileCsv(text, "os.csv", m, nullptr);
  ASSERT_TRUE(got.ok());
  EXPECT_FLOAT_EQ((*got)[0].values[3], static_cast<float>(std::log(1e-10)));
}

TEST(StreamCsvTest, ReadWholeFileErrorNamesPath) {
  StatusOr<std::string> got = ReadWholeFile("/nonexistent/dir/robot.csv");
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), StatusCode::kIoError);
  EXPECT_THAT(got.status().message(),
              HasSubstr("cannot open '/nonexistent/dir/robot.csv': No such file"));
}

TEST(StreamCsvTest, TheUntransformedMappingReadsTheToolsValuesAsWritten) {
  // What a robot sends (sed_replay, tools/replay): OpenFace's AU intensity as written; the default
  // mapping gives the model's input through the one transform the daemon applies too.
  const std::string text =
      "frame, face_id, timestamp, confidence, success, gaze_angle_x, gaze_angle_y, pose_Rx, "
      "pose_Ry, "
      "pose_Rz, AU01_r, AU02_r, AU04_r, AU05_r, AU06_r, AU07_r, AU09_r, AU10_r, AU12_r, AU14_r, "
      "AU15_r, AU17_r, AU20_r, AU23_r, AU25_r, AU26_r, AU45_r\n"
      "1, 0, 0.033, 0.98, 1, 0.1, -0.2, 0.3, 0.4, 0.5, 1.37, 0, 0, 0, 0, 0, 0, 0, 4.9, 0, 0, 0, 0, "
      "0, 0, 0, 0.2\n";
  const InputMapping model = InputMapping::Default();
  StatusOr<std::vector<Sample>> raw =
      ParseOpenFaceCsv(text, "of.csv", nullptr, model.Untransformed());
  StatusOr<std::vector<Sample>> scaled = ParseOpenFaceCsv(text, "of.csv", nullptr);
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  ASSERT_TRUE(scaled.ok()) << scaled.status().ToString();
  const int au01 = feat::kAU01 - feat::kGazeYaw, au12 = feat::kAU12 - feat::kGazeYaw;
  EXPECT_FLOAT_EQ((*raw)[0].values[au01], 1.37f);
  EXPECT_FLOAT_EQ((*raw)[0].values[au12], 4.9f);
  EXPECT_EQ((*scaled)[0].values[au12], model.ToModel(feat::kAU12, 4.9f));  // bit for bit
  EXPECT_FLOAT_EQ((*scaled)[0].values[au12], 0.98f);
  EXPECT_EQ((*raw)[0].values[2], (*scaled)[0].values[2]);  // head yaw (pose_Ry): no transform
  EXPECT_FLOAT_EQ((*raw)[0].values[2], 0.4f);
}

// An OpenFace file with AU01_r = 99 on one row and AU12_c = 0.5 on two (OpenFace writes 0-5 and
// 0/1): read as written and counted per column with its first line; with strict ranges the first
// such row is an error naming it.
TEST(StreamCsvTest, ValuesOutsideTheToolsDocumentedRangeAreCountedOrStrictErrors) {
  const std::string text =
      "timestamp, success, confidence, AU01_r, AU12_c\n"
      "0.0, 1, 0.9, 1.0, 0\n"
      "0.1, 1, 0.9, 99, 0.5\n"
      "0.2, 1, 0.9, 2.0, 0.5\n";
  StreamFileStats stats;
  StatusOr<std::vector<Sample>> samples = ParseOpenFaceCsv(text, "of.csv", &stats);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  ASSERT_EQ(samples->size(), 3u);
  EXPECT_FLOAT_EQ((*samples)[1].values[5], 99.f / 5);  // AU01 as written
  ASSERT_EQ(stats.out_of_range.size(), 2u);
  EXPECT_EQ(stats.out_of_range[0].column, "AU01_r");
  EXPECT_EQ(stats.out_of_range[0].range, "0 to 5");
  EXPECT_EQ(stats.out_of_range[0].count, 1);
  EXPECT_EQ(stats.out_of_range[0].first_line, 3);
  EXPECT_EQ(stats.out_of_range[1].column, "AU12_c");  // not read, still checked
  EXPECT_EQ(stats.out_of_range[1].range, "0 or 1");
  EXPECT_EQ(stats.out_of_range[1].count, 2);
  EXPECT_EQ(stats.out_of_range[1].first_line, 3);

  StatusOr<std::vector<Sample>> strict = ParseOpenFaceCsv(
      text, "of.csv", &stats, InputMapping::Default(), BadRowPolicy::kFail, kDefaultFaceId,
      /*strict_ranges=*/true);
  ASSERT_FALSE(strict.ok());
  EXPECT_NE(strict.status().message().find("of.csv:3: column 'AU01_r': '99' is outside "
                                           "OpenFace's documented range 0 to 5"),
            std::string::npos)
      << strict.status().ToString();
}

TEST(StreamCsvTest, DocumentedRangesMatchByPattern) {
  ASSERT_NE(FindDocumentedRange(StreamId::kOpenFace, "AU45_r"), nullptr);
  EXPECT_EQ(FindDocumentedRange(StreamId::kOpenFace, "AU45_r")->hi, 5);
  EXPECT_EQ(FindDocumentedRange(StreamId::kOpenFace, "AU_r"), nullptr);
  EXPECT_EQ(FindDocumentedRange(StreamId::kOpenFace, "pose_Rx"), nullptr);
  EXPECT_EQ(FindDocumentedRange(StreamId::kOpenFace, "confidence_x"), nullptr);
  EXPECT_EQ(FindDocumentedRange(StreamId::kRobot, "AU01_r"), nullptr);  // per tool
}

}  // namespace
}  // namespace sed
