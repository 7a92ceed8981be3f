#include "csv_rows.h"

#include <gtest/gtest.h>

namespace sed {
namespace {

v1::StreamSchema Schema(v1::Stream stream, std::vector<std::string> columns) {
  v1::StreamSchema s;
  s.set_stream(stream);
  for (auto& c : columns) s.add_source_columns(c);
  return s;
}

RowParser Parser(v1::Stream stream, std::vector<std::string> columns, const std::string& header) {
  auto format = FormatFor(Schema(stream, std::move(columns)));
  EXPECT_TRUE(format.ok());
  auto p = RowParser::FromHeader(*format, header);
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  return *p;
}

TEST(CsvRowsTest, OpenFaceColumnsByNameWithSpacesAndRawValues) {
  RowParser p = Parser(v1::STREAM_OPENFACE, {"pose_Rx", "AU01_r"},
                       "frame, face_id, timestamp, confidence, success, AU01_r, pose_Rx");
  RowParser::Row row;
  ASSERT_TRUE(p.Parse("3, 0, 0.1, 0.98, 1, 2.5, -0.25", &row).ok());
  EXPECT_TRUE(row.sample);
  EXPECT_DOUBLE_EQ(row.t, 0.1);
  ASSERT_EQ(row.value.values_size(), 2);
  EXPECT_FLOAT_EQ(row.value.values(0), -0.25f);
  EXPECT_FLOAT_EQ(row.value.values(1), 2.5f);  // raw: the daemon divides by 5
  EXPECT_EQ(row.value.stream(), v1::STREAM_OPENFACE);
  ASSERT_TRUE(p.Parse("4, 0, 0.2, 0, 0, 0, 0", &row).ok());
  EXPECT_FALSE(row.sample);  // no face
  EXPECT_DOUBLE_EQ(row.t, 0.2);
  ASSERT_TRUE(p.Parse("4, 1, 0.2, 0.9, 1, 1, 1", &row).ok());
  EXPECT_FALSE(row.sample);  // another face
  ASSERT_TRUE(p.Parse("5, 0, 0.3, 0.9, 1, , 1", &row).ok());
  EXPECT_TRUE(row.sample);
  EXPECT_EQ(row.value.missing_mask(), 2u);
  ASSERT_TRUE(p.Parse("5, 0, 0.3, 0.9, 1, , ", &row).ok());
  EXPECT_FALSE(row.sample);  // every value missing
}

// The face option (sedmon/face_rows.h, as predict --face-id): face 1's rows are samples, face 0's
// are not; every row says its face_id, also one without a sample.
TEST(CsvRowsTest, OpenFaceFaceOptionKeepsThatFacesRows) {
  auto format = FormatFor(Schema(v1::STREAM_OPENFACE, {"AU01_r"}));
  ASSERT_TRUE(format.ok());
  format->face = 1;
  auto p = RowParser::FromHeader(*format, "frame, face_id, timestamp, success, AU01_r");
  ASSERT_TRUE(p.ok());
  RowParser::Row row;
  ASSERT_TRUE(p->Parse("1, 0, 0.1, 1, 2.5", &row).ok());
  EXPECT_FALSE(row.sample);
  EXPECT_EQ(row.face_id, 0);
  ASSERT_TRUE(p->Parse("1, 1, 0.1, 1, 1.5", &row).ok());
  EXPECT_TRUE(row.sample);
  EXPECT_EQ(row.face_id, 1);
  EXPECT_FLOAT_EQ(row.value.values(0), 1.5f);
  ASSERT_TRUE(p->Parse("2, 1, 0.2, 0, 1.5", &row).ok());
  EXPECT_FALSE(row.sample);  // face 1 lost: no face
  // Without a face_id column the file is face 0's: face 1 has no rows.
  auto single = RowParser::FromHeader(*format, "frame, timestamp, success, AU01_r");
  ASSERT_TRUE(single.ok());
  ASSERT_TRUE(single->Parse("1, 0.1, 1, 2.5", &row).ok());
  EXPECT_FALSE(row.sample);
  // The other streams have no faces: a face's session reads all of their rows.
  auto robot = FormatFor(Schema(v1::STREAM_ROBOT, {"sonar_front"}));
  ASSERT_TRUE(robot.ok());
  robot->face = 1;
  auto rp = RowParser::FromHeader(*robot, "timestamp,sonar_front");
  ASSERT_TRUE(rp.ok());
  ASSERT_TRUE(rp->Parse("0.1,0.8", &row).ok());
  EXPECT_TRUE(row.sample);
}

// sed_stream --per-face's reading of each row's face: a face id is an integer 0..kMaxFaceId; a
// file without face_id is face 0's.
TEST(CsvRowsTest, FaceIdOfARow) {
  EXPECT_EQ(FaceIdField("\xEF\xBB\xBF"
                        "frame, face_id, timestamp"),
            1);
  EXPECT_EQ(FaceIdField("frame, timestamp, success"), -1);
  int face = -1;
  ASSERT_TRUE(RowFaceId("7, 3, 0.2", 1, &face));
  EXPECT_EQ(face, 3);
  ASSERT_TRUE(RowFaceId("7, 0.2", -1, &face));
  EXPECT_EQ(face, kDefaultFaceId);
  EXPECT_TRUE(RowFaceId("7, 1023, 0.2", 1, &face));
  for (const char* bad :
       {"7, 1024, 0.2", "7, 1.5, 0.2", "7, -1, 0.2", "7, x, 0.2", "7, , 0.2", "7"}) {
    EXPECT_FALSE(RowFaceId(bad, 1, &face)) << bad;
  }
}

TEST(CsvRowsTest, MissingColumnNamesItTheColumnCountAndSeparator) {
  auto format = FormatFor(Schema(v1::STREAM_OPENSMILE, {"F0_sma"}));
  ASSERT_TRUE(format.ok());
  auto p = RowParser::FromHeader(*format, "name,frameTime,F0_sma");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().message(),
            "missing column 'frameTime' in the header (1 columns, separator ';')");
}

TEST(CsvRowsTest, BadNumberNamesColumnFieldAndText) {
  RowParser p = Parser(v1::STREAM_OPENSMILE, {"F0_sma"}, "name;frameTime;F0_sma");
  RowParser::Row row;
  Status s = p.Parse("'unknown';0.01;abc", &row);
  EXPECT_EQ(s.message(), "column 'F0_sma' (field 3): expected a finite number, found 'abc'");
  s = p.Parse("'unknown';0.01;", &row);  // openSMILE leaves nothing empty
  EXPECT_EQ(s.message(),
            "column 'F0_sma' (field 3): expected a finite number, found an empty field");
  s = p.Parse("'unknown';0.01;nan", &row);
  EXPECT_FALSE(s.ok());
  s = p.Parse("'unknown';0.01", &row);
  EXPECT_EQ(s.message(), "expected 3 fields (as the header), found 2");
  ASSERT_TRUE(p.Parse("'unknown';0.01;120.5", &row).ok());
  EXPECT_FLOAT_EQ(row.value.values(0), 120.5f);
}

TEST(CsvRowsTest, DialogAndRobotReadTheirTimestampAndCrlfFreeLines) {
  RowParser d =
      Parser(v1::STREAM_DIALOG, {"robot_speaking", "robot_speech_duration", "user_speech_duration"},
             "timestamp,robot_speaking,robot_speech_duration,user_speech_duration");
  RowParser::Row row;
  ASSERT_TRUE(d.Parse("1.5,1,0.4,0", &row).ok());
  EXPECT_TRUE(row.sample);
  EXPECT_EQ(row.value.values_size(), 3);
  RowParser r = Parser(v1::STREAM_ROBOT, {"sonar_front", "face_distance"},
                       "\xEF\xBB\xBFtimestamp,sonar_front,face_distance");
  ASSERT_TRUE(r.Parse("2.0,1.25,", &row).ok());
  EXPECT_EQ(row.value.missing_mask(), 2u);
}

// The corpus reader's rule for the integer topics (sedmon/bad_rows.h): a zone outside 0..3 or a
// looking flag other than 0 / 1 is a bad row here too, so predict --skip-bad-rows drops what
// sed_stream drops.
TEST(CsvRowsTest, IntegerTopicsMustBeIntegersInTheirRange) {
  v1::StreamSchema schema = Schema(v1::STREAM_ROBOT, {"engagement_zone", "looking_at_robot"});
  schema.add_values("engagement_zone");
  schema.add_values("looking_at_robot");
  auto format = FormatFor(schema);
  ASSERT_TRUE(format.ok());
  auto p = RowParser::FromHeader(*format, "timestamp,engagement_zone,looking_at_robot");
  ASSERT_TRUE(p.ok());
  RowParser::Row row;
  ASSERT_TRUE(p->Parse("0.1,3,1", &row).ok());
  ASSERT_TRUE(p->Parse("0.2,,0", &row).ok());  // a missing topic is not a bad value
  EXPECT_EQ(p->Parse("0.3,4,1", &row).message(),
            "column 'engagement_zone': expected an integer 0..3, found '4'");
  EXPECT_EQ(p->Parse("0.4,2,0.5", &row).message(),
            "column 'looking_at_robot': expected an integer 0..1, found '0.5'");
}

}  // namespace
}  // namespace sed
