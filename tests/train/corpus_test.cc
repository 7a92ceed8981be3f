#include "sedmon/corpus.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "sedmon/corpus_report.h"

namespace sed {
namespace {

const std::string kTiny = std::string(SED_TEST_DATA_DIR) + "/corpus_tiny";

float Mean(const Block& b, int f) { return b.features[f]; }
float Var(const Block& b, int f) { return b.features[kNumRawFeatures + f]; }

TEST(CorpusTest, ListsInteractionFoldersInNameOrder) {
  auto ids = ListInteractions(kTiny);
  ASSERT_TRUE(ids.ok()) << ids.status().ToString();
  EXPECT_EQ(*ids, (std::vector<std::string>{"i1", "i2"}));
  EXPECT_EQ(ListInteractions(kTiny + "/nope").status().code(), StatusCode::kNotFound);
}

// Blocks computed by hand from tests/data/corpus_tiny/i1 (see the files).
TEST(CorpusTest, BlocksMatchHandComputedValues) {
  auto d = LoadInteraction(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_GE(d->blocks.size(), 20u);
  const Block& b0 = d->blocks[0];
  EXPECT_EQ(b0.index, 0);
  // robot.csv rows at 0.1 and 0.3: sonar 1 and 2, face distance 0.9 and empty.
  EXPECT_FLOAT_EQ(Mean(b0, feat::kSonarFront), 1.5f);
  EXPECT_FLOAT_EQ(Var(b0, feat::kSonarFront), 0.25f);
  EXPECT_FLOAT_EQ(Mean(b0, feat::kFaceDistance), 0.9f);
  EXPECT_FLOAT_EQ(Var(b0, feat::kFaceDistance), 0.0f);
  EXPECT_FLOAT_EQ(Mean(b0, feat::kLookingAtRobot), 0.5f);
  // openface.csv rows at 0.0 and 0.4 (the success-0 row at 0.2 is no sample): gaze_angle_x 0.1 and
  // 0.3; AU12_r 2.5 and 1.5, divided by 5.
  EXPECT_NEAR(Mean(b0, feat::kGazeYaw), 0.2f, 1e-6);
  EXPECT_NEAR(Var(b0, feat::kGazeYaw), 0.01f, 1e-6);
  EXPECT_NEAR(Mean(b0, feat::kAU12), 0.4f, 1e-6);
  EXPECT_NEAR(Var(b0, feat::kAU12), 0.01f, 1e-6);
  EXPECT_EQ(b0.samples[StreamIndex(StreamId::kOpenFace)], 2);
  // opensmile.csv rows at 0.0 and 0.25: F0 100 and 200.
  EXPECT_FLOAT_EQ(Mean(b0, feat::kF0), 150.0f);
  EXPECT_FLOAT_EQ(Var(b0, feat::kF0), 2500.0f);
  // dialog from TurnTalk (Robot turn 0-2 s) at 10 Hz: 0.0 .. 0.4 s into the turn.
  EXPECT_FLOAT_EQ(Mean(b0, feat::kRobotSpeaking), 1.0f);
  EXPECT_NEAR(Mean(b0, feat::kRobotSpeechDuration), 0.2f, 1e-6);
  EXPECT_NEAR(Var(b0, feat::kRobotSpeechDuration), 0.02f, 1e-6);
  EXPECT_FLOAT_EQ(Mean(b0, feat::kUserSpeechDuration), 0.0f);
  // block 1: robot rows 0.6 and 0.8 (sonar 3.0, 3.1); openSMILE F0 150 twice.
  const Block& b1 = d->blocks[1];
  EXPECT_NEAR(Mean(b1, feat::kSonarFront), 3.05f, 1e-6);
  EXPECT_NEAR(Var(b1, feat::kSonarFront), 0.0025f, 1e-6);
  EXPECT_FLOAT_EQ(Var(b1, feat::kF0), 0.0f);
}

TEST(CorpusTest, LabelsFollowTheRulesOfBothAnnotators) {
  auto d = LoadInteraction(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_TRUE(d->has_labels);
  const BlockLabels& l = d->labels;
  EXPECT_FALSE(l.usable[0]);  // centre 0.25 s: before the Interaction segment (0.5 s)
  EXPECT_TRUE(l.usable[1]);
  EXPECT_EQ(l.label[1], 0);
  EXPECT_EQ(l.a1[4], kNotUsable);  // annotator 1's TBD 2-3 s is cut out
  EXPECT_FALSE(l.usable[4]);
  EXPECT_EQ(l.a2[4], 0);
  EXPECT_EQ(l.label[8], 1);  // both say SED from 4 s
  EXPECT_EQ(l.label[9], 1);
  EXPECT_TRUE(l.usable[10]);  // 5.25 s: annotator 2 still SED, annotator 1 engaged
  EXPECT_EQ(l.label[10], kNoLabel);
  EXPECT_TRUE(l.usable[15]);
  EXPECT_FALSE(l.usable[16]);  // annotator 2's BD from 8 s: nothing after it is usable
  EXPECT_EQ(l.a1[16], 0);
}

TEST(CorpusTest, AbsentFilesAreReportedNotFatal) {
  auto d = LoadInteraction(kTiny, "i2", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_FALSE(d->has_labels);  // one annotator only
  EXPECT_FALSE(d->streams[StreamIndex(StreamId::kOpenFace)].present);
  EXPECT_TRUE(std::isnan(Mean(d->blocks[0], feat::kGazeYaw)));
  std::string notes;
  for (const auto& n : d->notes) notes += n + "\n";
  EXPECT_NE(notes.find("openface.csv absent"), std::string::npos) << notes;
  EXPECT_NE(notes.find("only one annotator"), std::string::npos) << notes;
  CorpusOptions single;
  single.labels_from_single_annotator = true;
  auto s = LoadInteraction(kTiny, "i2", single);
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->has_labels);
}

// A copy of corpus_tiny/i1 whose openface.csv is `openface` (the rest unchanged), in a fresh
// corpus.
std::string CorpusWithFaceFile(const std::string& name, const std::string& face_file,
                               const std::string& content) {
  const std::string dir = ::testing::TempDir() + "/sedmon_corpus_test_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/i1");
  for (const auto& entry : std::filesystem::directory_iterator(kTiny + "/i1")) {
    if (entry.path().filename() == "openface.csv") continue;
    std::filesystem::copy_file(entry.path(), dir + "/i1/" + entry.path().filename().string());
  }
  std::ofstream(dir + "/i1/" + face_file) << content;
  return dir;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string AllNotes(const InteractionData& d) {
  std::string notes;
  for (const auto& n : d.notes) notes += n + "\n";
  return notes;
}

// i1's openface.csv without the gaze columns: loads, gaze missing, the other features as before,
// and a note names the columns and the features.
TEST(CorpusTest, FaceFileWithoutGazeColumnsLoadsWithANote) {
  std::string text = ReadText(kTiny + "/i1/openface.csv");
  std::string no_gaze;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    // Fields 6 and 7 (gaze_angle_x, gaze_angle_y) out.
    size_t b = 0;
    for (int k = 0; k < 5; ++k) b = line.find(',', b) + 1;
    const size_t e = line.find(',', line.find(',', b) + 1) + 1;
    no_gaze += line.substr(0, b) + line.substr(e) + "\n";
  }
  ASSERT_EQ(no_gaze.find("gaze"), std::string::npos) << no_gaze.substr(0, 200);
  const std::string dir = CorpusWithFaceFile("no_gaze", "openface.csv", no_gaze);
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const Block& b0 = d->blocks[0];
  EXPECT_TRUE(std::isnan(Mean(b0, feat::kGazeYaw)));
  EXPECT_TRUE(std::isnan(Mean(b0, feat::kGazePitch)));
  EXPECT_NEAR(Mean(b0, feat::kAU12), 0.4f, 1e-6);  // as in BlocksMatchHandComputedValues
  EXPECT_EQ(b0.samples[StreamIndex(StreamId::kOpenFace)], 2);
  EXPECT_NE(AllNotes(*d).find("openface.csv: no column gaze_angle_x, gaze_angle_y: features "
                              "gaze_yaw, gaze_pitch missing"),
            std::string::npos)
      << AllNotes(*d);
  std::filesystem::remove_all(dir);
}

const std::string kPyFeatMulti = std::string(SED_FIXTURES_DIR) + "/pyfeat_multiface_sample.csv";

// An interaction whose openface.csv is Py-Feat's (the multi-face fixture: 371 rows, frames 0-200 at
// 10 fps, 170 faces of other people; tests/train/pyfeat_csv_test.cc) is read as Py-Feat by its
// header, and corpus check counts the dropped faces and says what the file was read as.
TEST(CorpusTest, PyFeatFaceFileIsReadAndItsDropsCounted) {
  const std::string dir = CorpusWithFaceFile("pyfeat", "openface.csv", ReadText(kPyFeatMulti));
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const StreamReport& face = d->streams[StreamIndex(StreamId::kOpenFace)];
  EXPECT_EQ(face.face_format, FaceFormat::kPyFeat);
  EXPECT_EQ(face.stats.rows, 371);
  EXPECT_EQ(face.stats.rows_no_face, 0);
  EXPECT_EQ(face.stats.rows_other_face, 170);
  EXPECT_EQ(face.samples, 201);
  EXPECT_DOUBLE_EQ(face.face_fps, 10.0);
  EXPECT_TRUE(face.face_fps_from_approx_time);
  // Block 0: frames 0-4 of the tracked person, AU12 0.037978012, 0.023278536, 0.044697158,
  // 0.09431431, 0.10661461 (lines 2, 4, 6, 8, 10); no gaze.
  const Block& b0 = d->blocks[0];
  EXPECT_EQ(b0.samples[StreamIndex(StreamId::kOpenFace)], 5);
  EXPECT_NEAR(Mean(b0, feat::kAU12), 0.0613765252, 1e-6);
  EXPECT_TRUE(std::isnan(Mean(b0, feat::kGazeYaw)));
  EXPECT_TRUE(std::isnan(Mean(b0, feat::kAU45)));
  EXPECT_NE(AllNotes(*d).find("openface.csv read as Py-Feat (10 fps, from approx_time): features "
                              "gaze_yaw, gaze_pitch, AU45 missing"),
            std::string::npos)
      << AllNotes(*d);

  auto corpus = LoadCorpus(dir, CorpusOptions{});
  ASSERT_TRUE(corpus.ok()) << corpus.status().ToString();
  const CorpusStats st = ComputeCorpusStats(*corpus);
  EXPECT_EQ(st.pyfeat_files, 1);
  EXPECT_EQ(st.openface_files, 0);
  const nlohmann::json j = CorpusStatsToJson(st);
  EXPECT_EQ(j["openface_rows_dropped"]["other_face"], 170);
  EXPECT_EQ(j["openface_rows_dropped"]["files"]["pyfeat"], 1);
  EXPECT_EQ(j["openface_rows_dropped"]["per_interaction"][0]["format"], "pyfeat");
  EXPECT_EQ(j["openface_rows_dropped"]["per_interaction"][0]["other_face"], 170);
  std::ostringstream text;
  PrintCorpusStats(st, text);
  EXPECT_NE(text.str().find("face files read as      0 OpenFace, 1 Py-Feat"), std::string::npos)
      << text.str();
  EXPECT_NE(text.str().find("openface rows dropped   0 no face (Py-Feat: no face or FaceScore < "
                            "0.5), 170 another face (Py-Feat: not the tracked face), of 371 rows"),
            std::string::npos)
      << text.str();

  // --face-format openface reads it as OpenFace, which it is not; --pyfeat-fps must fit
  // approx_time.
  CorpusOptions forced;
  forced.face_format = FaceFormat::kOpenFace;
  auto wrong = LoadInteraction(dir, "i1", forced);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("openface.csv:1: missing column 'timestamp'"),
            std::string::npos)
      << wrong.status().ToString();
  CorpusOptions fps;
  fps.pyfeat_fps = 10;
  auto given = LoadInteraction(dir, "i1", fps);
  ASSERT_TRUE(given.ok()) << given.status().ToString();
  EXPECT_FALSE(given->streams[StreamIndex(StreamId::kOpenFace)].face_fps_from_approx_time);
  fps.pyfeat_fps = 30;
  EXPECT_FALSE(LoadInteraction(dir, "i1", fps).ok());
  std::filesystem::remove_all(dir);
}

// pyfeat.csv is the face file's other name; both names in one folder is an error.
TEST(CorpusTest, PyFeatCsvIsTheOtherFaceFileName) {
  const std::string dir = CorpusWithFaceFile("pyfeat_name", "pyfeat.csv", ReadText(kPyFeatMulti));
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const StreamReport& face = d->streams[StreamIndex(StreamId::kOpenFace)];
  EXPECT_TRUE(face.present);
  EXPECT_EQ(std::filesystem::path(face.file).filename(), "pyfeat.csv");
  EXPECT_EQ(face.samples, 201);
  EXPECT_NE(AllNotes(*d).find("pyfeat.csv read as Py-Feat"), std::string::npos) << AllNotes(*d);
  std::filesystem::copy_file(kTiny + "/i1/openface.csv", dir + "/i1/openface.csv");
  auto both = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.status().message().find("both openface.csv and pyfeat.csv"), std::string::npos)
      << both.status().ToString();
  std::filesystem::remove_all(dir);
}

TEST(CorpusTest, ReadingJsonRecordsTheFaceFormat) {
  CorpusOptions o;
  nlohmann::json j = CorpusReadingJson(o);
  EXPECT_EQ(j["face_format"], "auto");
  EXPECT_TRUE(j["pyfeat_fps"].is_null());
  o.face_format = FaceFormat::kPyFeat;
  o.pyfeat_fps = 25;
  j = CorpusReadingJson(o);
  EXPECT_EQ(j["face_format"], "pyfeat");
  EXPECT_EQ(j["pyfeat_fps"], 25.0);
  EXPECT_EQ(*ParseFaceFormat("openface"), FaceFormat::kOpenFace);
  EXPECT_FALSE(ParseFaceFormat("py-feat").ok());
}

TEST(CorpusTest, OfflineLoaderAndStreamingIntegratorAgree) {
  auto loaded = LoadInteractionSamples(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(loaded.ok());
  auto whole = LoadInteraction(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(whole.ok());
  BlockIntegrator online;
  std::vector<Block> blocks;
  for (const Sample& s : loaded->samples) ASSERT_TRUE(online.Add(s, &blocks).ok());
  online.Finish(&blocks);
  ASSERT_EQ(blocks.size(), whole->blocks.size());
  for (size_t k = 0; k < blocks.size(); ++k) {
    for (int f = 0; f < kNumBlockFeatures; ++f) {
      const float a = blocks[k].features[f], b = whole->blocks[k].features[f];
      ASSERT_TRUE((std::isnan(a) && std::isnan(b)) || a == b) << "block " << k << " feature " << f;
    }
  }
}

TEST(CorpusTest, BlocksCsvHasTheDocumentedColumns) {
  auto corpus = LoadCorpus(kTiny, CorpusOptions{});
  ASSERT_TRUE(corpus.ok()) << corpus.status().ToString();
  std::ostringstream out;
  WriteBlocksCsv(*corpus, out);
  std::istringstream in(out.str());
  std::string header, first, second;
  std::getline(in, header);
  std::getline(in, first);
  std::getline(in, second);
  EXPECT_EQ(header.rfind("interaction,t,usable,label_a1,label_a2,annotated,sonar_front_mean,", 0),
            0u);
  EXPECT_NE(header.find(",user_speech_duration_var"), std::string::npos);
  EXPECT_EQ(first.rfind("i1,0,0,,,,1.5,0.9,", 0), 0u) << first;
  EXPECT_EQ(second.rfind("i1,0.5,1,0,0,0,3.05,", 0), 0u) << second;
  int fields = 1;
  for (char c : header) fields += c == ',';
  EXPECT_EQ(fields, 6 + 96);
}

TEST(CorpusTest, StatsCountInteractionsAndKappa) {
  auto corpus = LoadCorpus(kTiny, CorpusOptions{});
  ASSERT_TRUE(corpus.ok());
  CorpusStats st = ComputeCorpusStats(*corpus);
  EXPECT_EQ(st.interactions, 2);
  EXPECT_EQ(st.labelled, 1);
  // i1/openface.csv: 50 rows, one with success 0; i2 has no openface.csv.
  ASSERT_EQ(st.face_rows.size(), 1u);
  EXPECT_EQ(st.face_rows[0].id, "i1");
  EXPECT_EQ(st.face_rows_total.rows, 50);
  EXPECT_EQ(st.face_rows_total.no_face, 1);
  EXPECT_EQ(st.face_rows_total.other_face, 0);
  const nlohmann::json j = CorpusStatsToJson(st);
  EXPECT_EQ(j["openface_rows_dropped"]["no_face"], 1);
  EXPECT_EQ(j["openface_rows_dropped"]["per_interaction"][0]["id"], "i1");
  std::ostringstream text;
  PrintCorpusStats(st, text);
  EXPECT_NE(text.str().find("openface rows dropped   1 no face (success 0), 0 another face"),
            std::string::npos)
      << text.str();
  EXPECT_GT(st.kappa, 0.0);
  EXPECT_LT(st.kappa, 1.0);
}

}  // namespace
}  // namespace sed

#include <filesystem>
#include <fstream>

#include "sedmon/synth.h"

namespace sed {
namespace {

// i1's annotated interaction is 0.5 - 9.5 s. With robot.csv alone, cut to 2.0 - 6.0 s, the
// annotated stretches without samples at both edges are missing blocks, as a gap in the middle
// would be; the daemon's extent (kSamples) stays the samples' span.
TEST(CorpusTest, AnnotatedEdgesWithoutSamplesAreMissingBlocks) {
  namespace fs = std::filesystem;
  const std::string dir = ::testing::TempDir() + "/sedmon_edges_corpus_test";
  fs::remove_all(dir);
  fs::create_directories(dir + "/i1");
  for (const char* f : {"annotator1.eaf", "annotator2.eaf"})
    fs::copy_file(kTiny + "/i1/" + f, dir + "/i1/" + f);
  {
    std::ifstream in(kTiny + "/i1/robot.csv");
    std::ofstream out(dir + "/i1/robot.csv");
    std::string line;
    std::getline(in, line);
    out << line << "\n";
    while (std::getline(in, line)) {
      const double t = std::stod(line.substr(0, line.find(',')));
      if (t >= 2.0 && t < 6.0) out << line << "\n";
    }
  }
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_FALSE(d->blocks.empty());
  EXPECT_EQ(d->blocks.front().index, 1);  // 0.5 s, the annotation's start
  EXPECT_EQ(d->blocks.back().index, 18);  // [9.0, 9.5): the annotation's last block
  for (size_t k = 1; k < d->blocks.size(); ++k)
    ASSERT_EQ(d->blocks[k].index, d->blocks[k - 1].index + 1);
  auto all_missing = [](const Block& b) {
    for (float v : b.features)
      if (!std::isnan(v)) return false;
    return true;
  };
  for (const Block& b : d->blocks) {
    const bool has_samples = b.index >= 4 && b.index <= 11;  // robot rows 2.0 .. 5.8 s
    EXPECT_EQ(all_missing(b), !has_samples) << "block " << b.index;
  }
  ASSERT_TRUE(d->has_labels);
  EXPECT_TRUE(d->labels.usable[12 - 1]);   // block 12 (6.25 s): inside, labelled, no sample
  EXPECT_FALSE(d->labels.usable[17 - 1]);  // after annotator 2's BD at 8 s
  std::string notes;
  for (const auto& n : d->notes) notes += n + "\n";
  EXPECT_NE(notes.find("3 + 7 missing blocks at the edges"), std::string::npos) << notes;

  CorpusOptions samples_only;
  samples_only.extent = CorpusOptions::Extent::kSamples;
  auto s = LoadInteraction(dir, "i1", samples_only);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->blocks.front().index, 4);
  EXPECT_EQ(s->blocks.back().index, 11);
  fs::remove_all(dir);
}

// The synthetic corpus is written in the formats our parsers read, end to end.
TEST(CorpusTest, SyntheticCorpusLoadsThroughThePipeline) {
  const std::string dir = ::testing::TempDir() + "/sedmon_synth_corpus_test";
  std::filesystem::remove_all(dir);
  SynthOptions o;
  o.interactions = 4;
  o.seed = 3;
  o.duration_scale = 0.1;
  ASSERT_TRUE(WriteSynthCorpus(o, dir, nullptr).ok());
  std::vector<Status> errors;
  auto corpus = LoadCorpus(dir, CorpusOptions{}, nullptr, &errors);
  ASSERT_TRUE(corpus.ok()) << corpus.status().ToString();
  EXPECT_TRUE(errors.empty()) << errors[0].ToString();
  ASSERT_EQ(corpus->size(), 4u);
  for (const InteractionData& d : *corpus) {
    EXPECT_TRUE(d.has_labels) << d.id;
    EXPECT_GT(d.blocks.size(), 20u) << d.id;
    for (const StreamReport& s : d.streams) EXPECT_TRUE(s.present) << d.id << " " << s.file;
  }
  const CorpusStats st = ComputeCorpusStats(*corpus);
  EXPECT_GT(st.labelled_blocks, 0);
  std::filesystem::remove_all(dir);
}

// A copy of corpus_tiny/i1 with `file` replaced by `content` (the issue 26 checks: one damaged
// file each).
std::string CorpusWithDamagedFile(const std::string& name, const std::string& file,
                                  const std::string& content) {
  const std::string dir = ::testing::TempDir() + "/sedmon_corpus_damaged_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/i1");
  for (const auto& entry : std::filesystem::directory_iterator(kTiny + "/i1"))
    std::filesystem::copy_file(entry.path(), dir + "/i1/" + entry.path().filename().string());
  std::ofstream(dir + "/i1/" + file, std::ios::trunc) << content;
  return dir;
}

std::string Replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// annotator1.eaf of i1: Interaction [0.5, 9.5] Mono; Engagement TBD [2, 3] (line 25), SED [4, 5]
// (line 30). Moving the TBD's end (ts4) to 4.5 s makes it overlap the SED.
const std::string kLongTbd = "TIME_SLOT_ID=\"ts4\" TIME_VALUE=\"4500\"";

TEST(CorpusTest, OverlappingEngagementSegmentsAreAnErrorNamingBoth) {
  std::string eaf = Replaced(ReadText(kTiny + "/i1/annotator1.eaf"),
                             "TIME_SLOT_ID=\"ts4\" TIME_VALUE=\"3000\"", kLongTbd);
  eaf = Replaced(eaf, "<ANNOTATION_VALUE>TBD</ANNOTATION_VALUE>",
                 "<ANNOTATION_VALUE>SED</ANNOTATION_VALUE>");
  const std::string dir = CorpusWithDamagedFile("overlap", "annotator1.eaf", eaf);
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find(
                "annotator1.eaf:30: tier Engagement: segment SED [4.000 s, 5.000 s] (line 30) "
                "overlaps segment SED [2.000 s, 4.500 s] (line 25)"),
            std::string::npos)
      << d.status().ToString();
  std::filesystem::remove_all(dir);
}

TEST(CorpusTest, TbdOverlappingASedIsANote) {
  const std::string eaf = Replaced(ReadText(kTiny + "/i1/annotator1.eaf"),
                                   "TIME_SLOT_ID=\"ts4\" TIME_VALUE=\"3000\"", kLongTbd);
  const std::string dir = CorpusWithDamagedFile("tbd_sed", "annotator1.eaf", eaf);
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_NE(AllNotes(*d).find("annotator1.eaf: tier Engagement: TBD [2.000 s, 4.500 s] (line 25) "
                              "overlaps SED [4.000 s, 5.000 s] (line 30): the overlap is cut out "
                              "as TBD"),
            std::string::npos)
      << AllNotes(*d);
  std::filesystem::remove_all(dir);
}

TEST(CorpusTest, UnknownTiersAreNoted) {
  const std::string eaf =
      Replaced(ReadText(kTiny + "/i1/annotator1.eaf"), "    <LINGUISTIC_TYPE ",
               "    <TIER LINGUISTIC_TYPE_REF=\"default-lt\" TIER_ID=\"Gesture\"/>\n"
               "    <TIER LINGUISTIC_TYPE_REF=\"default-lt\" TIER_ID=\"engagement\"/>\n"
               "    <LINGUISTIC_TYPE ");
  const std::string dir = CorpusWithDamagedFile("tiers", "annotator1.eaf", eaf);
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_NE(AllNotes(*d).find("annotator1.eaf: tiers not read: Gesture, engagement"),
            std::string::npos)
      << AllNotes(*d);
  // The original has only the tiers sedmon reads: no such note.
  auto original = LoadInteraction(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(original.ok());
  EXPECT_EQ(AllNotes(*original).find("tiers not read"), std::string::npos) << AllNotes(*original);
  std::filesystem::remove_all(dir);
}

TEST(CorpusTest, ValuesOutsideOpenFacesRangeAreANoteOrWithStrictRangesAnError) {
  // Row 1 (line 2) of i1's openface.csv has AU12_r 2.50: make it 99.
  const std::string text = ReadText(kTiny + "/i1/openface.csv");
  const std::string damaged = Replaced(text, "0.50, 2.50,", "0.50, 99,");
  const std::string dir = CorpusWithDamagedFile("au_range", "openface.csv", damaged);
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_NE(AllNotes(*d).find("openface.csv: column AU12_r: 1 value outside OpenFace's "
                              "documented range 0 to 5, the first at " +
                              dir + "/i1/openface.csv:2"),
            std::string::npos)
      << AllNotes(*d);
  CorpusOptions strict;
  strict.strict_ranges = true;
  auto s = LoadInteraction(dir, "i1", strict);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("openface.csv:2: column 'AU12_r': '99' is outside"),
            std::string::npos)
      << s.status().ToString();
  ASSERT_TRUE(LoadInteraction(kTiny, "i1", strict).ok());  // the original is inside every range
  std::filesystem::remove_all(dir);
}

TEST(CorpusTest, StreamFileWithAHeaderAndNoRowsIsNoted) {
  const std::string text = ReadText(kTiny + "/i1/opensmile.csv");
  const std::string dir =
      CorpusWithDamagedFile("no_rows", "opensmile.csv", text.substr(0, text.find('\n') + 1));
  auto d = LoadInteraction(dir, "i1", CorpusOptions{});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_NE(AllNotes(*d).find("opensmile.csv: a header and no rows: opensmile features missing"),
            std::string::npos)
      << AllNotes(*d);
  auto original = LoadInteraction(kTiny, "i1", CorpusOptions{});
  ASSERT_TRUE(original.ok());
  EXPECT_EQ(AllNotes(*original).find("no rows"), std::string::npos);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace sed
