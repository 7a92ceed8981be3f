#include "sedmon/pyfeat_csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace sed {
namespace {

using ::testing::HasSubstr;

const std::string kFixtures = std::string(SED_FIXTURES_DIR) + "/";
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string Read(const std::string& path) {
  StatusOr<std::string> text = ReadWholeFile(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  return text.ok() ? *text : std::string();
}

// Value indices of the openface stream (infer/features/include/sedmon/features.h).
constexpr int kGazeYaw = 0, kGazePitch = 1, kHeadYaw = 2, kHeadPitch = 3, kHeadRoll = 4;
constexpr int kAu01 = 5, kAu12 = 13, kAu26 = 20, kAu45 = 21;

// The kept face of frame `frame`, or null.
const PyFeatKeptFace* KeptAt(const PyFeatFileInfo& info, int64_t frame) {
  for (const PyFeatKeptFace& k : info.kept) {
    if (k.frame == frame) return &k;
  }
  return nullptr;
}

// pyfeat_sample.csv: 145 rows, frames 0-90 (54 with two faces, 37 with one: counted with awk), all
// FaceScore >= 0.501; approx_time 00:00 for frames 0-9, ..., 00:09 for frame 90. The person in
// front has FaceRectX 280-291 and width ~70; the second face, behind, FaceRectX 190-199, width ~36.
TEST(PyFeatCsvTest, RealFileKeepsThePersonInFront) {
  const std::string text = Read(kFixtures + "pyfeat_sample.csv");
  ASSERT_TRUE(LooksLikePyFeatCsv(text));
  StreamFileStats stats;
  PyFeatFileInfo info;
  auto samples = ParsePyFeatCsv(text, "pyfeat_sample.csv", PyFeatOptions{}, &stats, &info);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, 145);
  EXPECT_EQ(stats.rows_no_face, 0);
  EXPECT_EQ(stats.rows_other_face, 54);
  ASSERT_EQ(samples->size(), 91u);
  EXPECT_EQ(info.frames, 91);
  EXPECT_EQ(info.track_starts, 1);
  // Frame 89 at 00:08 and frame 90 at 00:09: every rate in (89/9, 10] fits; 10 is used.
  EXPECT_TRUE(info.fps_from_approx_time);
  EXPECT_DOUBLE_EQ(info.fps, 10.0);
  EXPECT_DOUBLE_EQ(info.fps_low, 89.0 / 9.0);
  ASSERT_EQ(info.kept.size(), 91u);
  for (const PyFeatKeptFace& k : info.kept) {
    EXPECT_GE(k.x, 280.0) << "frame " << k.frame;
    EXPECT_LE(k.x, 292.0) << "frame " << k.frame;
  }
  // Line 2 (frame 0, the face in front; line 3 is the face behind): Pitch -21.80504123716981,
  // Roll 6.690459591466057, Yaw -6.408598099317921, AU01 0.5490828, AU12 0.17380577, AU26
  // 0.46262372, AU43 0.2599256.
  const Sample& s0 = (*samples)[0];
  EXPECT_EQ(s0.stream, StreamId::kOpenFace);
  EXPECT_DOUBLE_EQ(s0.t, 0.0);
  EXPECT_EQ(KeptAt(info, 0)->line, 2);
  EXPECT_FLOAT_EQ(s0.values[kHeadPitch], static_cast<float>(21.80504123716981 * kDeg));
  EXPECT_FLOAT_EQ(s0.values[kHeadYaw], static_cast<float>(-6.408598099317921 * kDeg));
  EXPECT_FLOAT_EQ(s0.values[kHeadRoll], static_cast<float>(6.690459591466057 * kDeg));
  EXPECT_FLOAT_EQ(s0.values[kAu01], 0.5490828f);
  EXPECT_FLOAT_EQ(s0.values[kAu12], 0.17380577f);
  EXPECT_FLOAT_EQ(s0.values[kAu26], 0.46262372f);
  EXPECT_EQ(s0.missing_mask, (1u << kGazeYaw) | (1u << kGazePitch) | (1u << kAu45));
  // Line 146, frame 90 (alone): t = 9 s, AU12 0.07193447.
  EXPECT_DOUBLE_EQ(samples->back().t, 9.0);
  EXPECT_FLOAT_EQ(samples->back().values[kAu12], 0.07193447f);
  for (size_t i = 1; i < samples->size(); ++i) {
    EXPECT_NEAR((*samples)[i].t - (*samples)[i - 1].t, 0.1, 1e-9) << i;
  }
  EXPECT_EQ(stats.missing_features, (std::vector<std::string>{"gaze_yaw", "gaze_pitch", "AU45"}));
  EXPECT_TRUE(stats.missing_columns.empty());
  EXPECT_EQ(stats.used_columns.front(), "frame");
  EXPECT_EQ(stats.used_columns.size(), 1u + 3u + 16u);
}

// pyfeat_multiface_sample.csv: 371 rows, frames 0-200 (35 with one face, 162 with two, 4 with
// three). The person tracked has FaceRectX 252-282, FaceRectY 162-176, width 48-57; a small face
// (width ~16) sits at FaceRectX ~410, FaceRectY ~270; a third face of the person's size appears
// below, FaceRectY 375-382, in frames 66, 92, 95, 103, 104, 106 and 127. In frame 127 that third
// face (58.7 x 65) is larger than the person's (48.2 x 60): only the tracking keeps the person.
TEST(PyFeatCsvTest, MultiFaceFileTracksOnePerson) {
  const std::string text = Read(kFixtures + "pyfeat_multiface_sample.csv");
  StreamFileStats stats;
  PyFeatFileInfo info;
  auto samples = ParsePyFeatCsv(text, "multi.csv", PyFeatOptions{}, &stats, &info);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(stats.rows, 371);
  EXPECT_EQ(stats.rows_no_face, 0);
  EXPECT_EQ(stats.rows_other_face, 162 + 2 * 4);
  ASSERT_EQ(samples->size(), 201u);
  EXPECT_EQ(info.track_starts, 1);
  EXPECT_DOUBLE_EQ(info.fps, 10.0);
  for (const PyFeatKeptFace& k : info.kept) {
    EXPECT_GE(k.x, 250.0) << "frame " << k.frame;
    EXPECT_LE(k.x, 283.0) << "frame " << k.frame;
    EXPECT_GE(k.y, 160.0) << "frame " << k.frame;
    EXPECT_LE(k.y, 177.0) << "frame " << k.frame;
  }
  // Which row each three-face frame kept (the person's is the first of the frame's rows).
  EXPECT_EQ(KeptAt(info, 66)->line, 131);   // not 132 (FaceRectY 375, same width)
  EXPECT_EQ(KeptAt(info, 103)->line, 177);  // not 178 (the small face) nor 179 (below)
  EXPECT_EQ(KeptAt(info, 127)->line, 225);  // not 227, the largest face of the frame
  // The samples carry the kept rows' values: frame 103 at t = 10.3 s, AU12 0.20546946 (line 177;
  // 0.10057121 and 0.62694496 on the other two), Yaw 13.291444242398542.
  const Sample& s103 = (*samples)[103];
  EXPECT_NEAR(s103.t, 10.3, 1e-9);
  EXPECT_FLOAT_EQ(s103.values[kAu12], 0.20546946f);
  EXPECT_FLOAT_EQ(s103.values[kHeadYaw], static_cast<float>(13.291444242398542 * kDeg));
  EXPECT_FLOAT_EQ((*samples)[127].values[kAu12], 0.04017459f);  // line 225, not 0.86518127
}

// One frame per line after the header, faces given as (x, y, w, h, score); the pose and AU columns
// a constant unless given.
struct Face {
  double x, y, w, h, score;
  double au12 = 0.5;
};
std::string Header() {
  return "frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,Pitch,Roll,Yaw,AU01,"
         "AU12,AU43,input,approx_time\n";
}
std::string Row(int frame, const Face& f, int fps = 10) {
  const int s = frame / fps;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%d,%g,%g,%g,%g,%g,10,-30,20,0.25,%g,0.9,v.mp4,%02d:%02d\n", frame,
                f.x, f.y, f.w, f.h, f.score, f.au12, s / 60, s % 60);
  return buf;
}

// The documented units, signs and AU mapping, on one row: Pitch 10, Roll -30, Yaw 20 degrees;
// AU01 0.25, AU12 0.5; AU43 0.9 is not read (AU45 stays missing); no gaze.
TEST(PyFeatCsvTest, UnitsSignsAndActionUnits) {
  const std::string text = Header() + Row(0, {100, 100, 50, 60, 0.9});
  StreamFileStats stats;
  PyFeatOptions options;
  options.fps = 25;
  auto samples = ParsePyFeatCsv(text, "u.csv", options, &stats, nullptr);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  ASSERT_EQ(samples->size(), 1u);
  const Sample& s = (*samples)[0];
  EXPECT_FLOAT_EQ(s.values[kHeadPitch], static_cast<float>(-10 * kDeg));  // kPitchSign -1
  EXPECT_FLOAT_EQ(s.values[kHeadYaw], static_cast<float>(20 * kDeg));
  EXPECT_FLOAT_EQ(s.values[kHeadRoll], static_cast<float>(-30 * kDeg));
  EXPECT_FLOAT_EQ(s.values[kAu01], 0.25f);  // the probability itself in model space
  EXPECT_FLOAT_EQ(s.values[kAu12], 0.5f);
  EXPECT_TRUE((s.missing_mask >> kAu45) & 1);
  EXPECT_TRUE((s.missing_mask >> kGazeYaw) & 1);
  EXPECT_TRUE((s.missing_mask >> kGazePitch) & 1);
  // AU02 ... AU26 other than AU01 and AU12 are absent from this header: missing, and listed.
  EXPECT_EQ(__builtin_popcountll(s.missing_mask), 3 + 14);
  EXPECT_EQ(stats.missing_columns.size(), 14u);
  EXPECT_EQ(stats.missing_columns.front(), "AU02");
  // What a robot replaying the file sends (no transform): OpenFace's 0-5 scale, 5 x p.
  auto raw = ParsePyFeatCsv(text, "u.csv", options, nullptr, nullptr,
                            InputMapping::Default().Untransformed());
  ASSERT_TRUE(raw.ok());
  EXPECT_FLOAT_EQ((*raw)[0].values[kAu12], 2.5f);
  // The empty cells of a frame without a face (pandas writes NaN as empty) are no face.
  const std::string no_face = Header() + Row(0, {100, 100, 50, 60, 0.9}) +
                              "1,,,,,,,,,,,,v.mp4,00:00\n" + Row(2, {100, 100, 50, 60, 0.4});
  samples = ParsePyFeatCsv(no_face, "n.csv", options, &stats, nullptr);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(samples->size(), 1u);
  EXPECT_EQ(stats.rows_no_face, 2);  // the empty row and FaceScore 0.4 < kPyFeatMinFaceScore
  // An empty value cell of a face is a missing value.
  const std::string gap = Header() + "0,100,100,50,60,0.9,,-30,20,0.25,0.5,0.9,v.mp4,00:00\n";
  samples = ParsePyFeatCsv(gap, "g.csv", options, nullptr, nullptr);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_TRUE(((*samples)[0].missing_mask >> kHeadPitch) & 1);
}

// The tracking rule: the largest face first; then the nearest within the gates, even when a larger
// face appears; a frame whose faces all fail the gates gives no sample; after kTrackLostSeconds
// without a kept face, the largest face again.
TEST(PyFeatCsvTest, TrackingRuleAndGates) {
  const Face a{100, 100, 50, 50, 0.99, 0.1};  // first frame: smaller than b
  const Face b{300, 100, 60, 60, 0.90, 0.2};
  const Face b_moved{310, 105, 62, 60, 0.95, 0.3};
  const Face big{500, 100, 120, 120, 0.99, 0.4};
  const Face b_far{300 + 60, 100, 60, 60, 0.9, 0.5};  // centre 60 px away: > 0.5 x 60
  const Face b_grown{300, 100, 95, 95, 0.9, 0.6};     // size ratio 1.58 > 1.5
  std::string text = Header() + Row(0, a) + Row(0, b) + Row(1, big) + Row(1, b_moved) + Row(1, a) +
                     Row(2, b_far) + Row(3, b_grown) + Row(3, a);
  // Frames 4-14 without a face: the track is lost (t 1.5 - 0.1 > 1 s); frame 15 starts afresh.
  text += Row(15, a) + Row(15, b);
  StreamFileStats stats;
  PyFeatFileInfo info;
  PyFeatOptions options;
  options.fps = 10;  // the rows' approx_time spans too little to derive it
  auto samples = ParsePyFeatCsv(text, "track.csv", options, &stats, &info);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  ASSERT_EQ(samples->size(), 3u);
  EXPECT_FLOAT_EQ((*samples)[0].values[kAu12], 0.2f);  // frame 0: b, the larger
  EXPECT_FLOAT_EQ((*samples)[1].values[kAu12], 0.3f);  // frame 1: b moved, not big
  EXPECT_DOUBLE_EQ((*samples)[2].t, 1.5);
  EXPECT_FLOAT_EQ((*samples)[2].values[kAu12], 0.2f);  // frame 15: the largest again
  EXPECT_EQ(info.track_starts, 2);
  EXPECT_EQ(stats.rows_other_face, 1 + 2 + 1 + 2 + 1);  // frames 0, 1, 2, 3, 15
  EXPECT_EQ(stats.rows_no_face, 0);
  // Frames 2 and 3 kept nothing although b was still near: the gates are not loose.
  EXPECT_EQ(KeptAt(info, 2), nullptr);
  EXPECT_EQ(KeptAt(info, 3), nullptr);
}

TEST(PyFeatCsvTest, FrameRateFromTheFlagOrApproxTime) {
  // 30 frames per second: frames 0, 15, 30, 45, ... (skip_frames 15) over 40 s: every rate in
  // (1185 / 40, 30] fits (frame 1185 at 00:39), 1.25 % of doubt.
  std::string text = Header();
  for (int f = 0; f <= 1200; f += 15) text += Row(f, {100, 100, 50, 50, 0.9}, /*fps=*/30);
  PyFeatFileInfo info;
  auto samples = ParsePyFeatCsv(text, "r.csv", PyFeatOptions{}, nullptr, &info);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_DOUBLE_EQ(info.fps, 30.0);
  EXPECT_DOUBLE_EQ(info.fps_low, 1185.0 / 40.0);
  EXPECT_DOUBLE_EQ(samples->back().t, 40.0);
  PyFeatOptions given;
  given.fps = 30;
  samples = ParsePyFeatCsv(text, "r.csv", given, nullptr, &info);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_FALSE(info.fps_from_approx_time);
  // A rate approx_time contradicts is an error naming the first row that disagrees: frame 105
  // (line 9) is at 00:03, 4.2 s at 25 fps. Frame 75 (00:02, exactly 3 s at 25 fps) lies on a
  // second's boundary, where a rate given with fewer digits than the video's may round either way.
  given.fps = 25;
  samples = ParsePyFeatCsv(text, "r.csv", given, nullptr, &info);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(),
              HasSubstr("r.csv:9: column 'approx_time': 00:03, but frame 105 at 25 fps is 4.2 s"));
  // Two seconds of rows leave too much doubt; no approx_time column leaves none to use.
  std::string short_text = Header();
  for (int f = 0; f <= 40; f += 15) short_text += Row(f, {100, 100, 50, 50, 0.9}, 30);
  samples = ParsePyFeatCsv(short_text, "s.csv", PyFeatOptions{}, nullptr, nullptr);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(),
              HasSubstr("s.csv:1: cannot derive the frame rate from approx_time: frames 0 ... 30 "
                        "fit any rate in (15, 30] fps"));
  const std::string no_time =
      "frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,AU12\n0,1,1,5,5,0.9,0.5\n";
  samples = ParsePyFeatCsv(no_time, "t.csv", PyFeatOptions{}, nullptr, nullptr);
  ASSERT_FALSE(samples.ok());
  EXPECT_THAT(samples.status().message(), HasSubstr("t.csv:1: no frame rate"));
  given.fps = 10;
  EXPECT_TRUE(ParsePyFeatCsv(no_time, "t.csv", given, nullptr, nullptr).ok());
}

// Every error names "<file>:<line>", the column and what was found.
TEST(PyFeatCsvTest, ErrorsNameFileLineAndColumn) {
  const std::string ok_row = Row(0, {100, 100, 50, 50, 0.9});
  auto expect_error = [](const std::string& text, const std::string& what) {
    auto samples = ParsePyFeatCsv(text, "e.csv", PyFeatOptions{}, nullptr, nullptr);
    ASSERT_FALSE(samples.ok()) << what;
    EXPECT_THAT(samples.status().message(), HasSubstr(what));
  };
  expect_error("", "e.csv:1: empty file");
  expect_error("frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,AU12\n0,1,1,1,1,0.5\n",
               "e.csv:1: missing column 'FaceScore'");
  expect_error(Header() + ok_row + "1,100,100,50,50,0.9,nan,-30,20,0.25,0.5,0.9,v.mp4,00:00\n",
               "e.csv:3: column 'Pitch' (field 7): expected a finite number, found 'nan'");
  expect_error(Header() + ok_row + "1,100,100,50,50,0.9,10,-30,20,0.25,1.5,0.9,v.mp4,00:00\n",
               "e.csv:3: column 'AU12' (field 11): expected a probability in [0, 1], found '1.5'");
  expect_error(Header() + Row(5, {100, 100, 50, 50, 0.9}) + ok_row,
               "e.csv:3: column 'frame' (field 1): expected a frame >= the previous row's 5");
  expect_error(Header() + "0.5,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:00\n",
               "e.csv:2: column 'frame' (field 1): expected a frame number");
  expect_error(Header() + "0,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,0:0\n",
               "e.csv:2: column 'approx_time' (field 14): expected a time mm:ss, found '0:0'");
  expect_error(Header() + "0,,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:00\n",
               "e.csv:2: column 'FaceRectX' (field 2): expected a number (FaceScore is given");
  expect_error(Header() + "0,100,100,0,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:00\n",
               "e.csv:2: column 'FaceRectWidth' (field 4): expected a width > 0, found '0'");
  expect_error(Header() + "0,100,100,50,50,0.9,10,-30,20\n",
               "e.csv:2: expected 14 fields (as the header on line 1), found 9");
  expect_error(Header() + "0,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,\"v.mp4,00:00\n",
               "e.csv:2: unterminated or misplaced quote");
  // Frame 20 at 00:00 needs more than 20 fps, frame 30 at 00:02 at most 15.
  expect_error(Header() + "20,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:00\n" +
                   "30,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,v.mp4,00:02\n",
               "e.csv:3: column 'approx_time': no frame rate fits both this row and line 2");
  // The index column to_csv writes repeats `frame`: both must agree.
  const std::string twice =
      "frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,AU12,"
      "frame,approx_time\n0,1,1,5,5,0.9,0.5,1,00:00\n";
  expect_error(twice, "e.csv:2: column 'frame' (field 8): expected the frame of field 1 (0)");
  expect_error("frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,AU12,AU12\n",
               "e.csv:1: column 'AU12' appears twice in the header (fields 7 and 8)");
  expect_error("frame,FaceRectX,FaceRectY,FaceRectWidth,FaceRectHeight,FaceScore,input\n",
               "e.csv:1: none of Py-Feat's value columns");
  // A quoted field holding a ',' (a file path) is one field.
  const std::string quoted = Header() +
                             "0,100,100,50,50,0.9,10,-30,20,0.25,0.5,0.9,\"a,b.mp4\","
                             "00:00\n";
  PyFeatOptions options;
  options.fps = 10;
  EXPECT_TRUE(ParsePyFeatCsv(quoted, "q.csv", options, nullptr, nullptr).ok());
}

TEST(PyFeatCsvTest, HeaderSniffing) {
  EXPECT_TRUE(LooksLikePyFeatCsv(Header()));
  EXPECT_TRUE(LooksLikePyFeatCsv("\xEF\xBB\xBF\n" + Header()));
  EXPECT_FALSE(LooksLikePyFeatCsv(Read(kFixtures + "openface_2x_sample.csv")));
  EXPECT_FALSE(LooksLikePyFeatCsv("frame,FaceScore,AU01,AU01_r\n"));
  EXPECT_FALSE(LooksLikePyFeatCsv(""));
}

}  // namespace
}  // namespace sed
