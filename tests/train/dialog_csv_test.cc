#include "sedmon/dialog_csv.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <charconv>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "sedmon/atomic_file.h"
#include "sedmon/corpus.h"
#include "sedmon/synth.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

fs::path TempDir(const std::string& name) {
  fs::path p = fs::temp_directory_path() /
               ("sed_dialog_csv_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

Sample Dialog(double t, float speaking, float robot_s, float user_s) {
  Sample s;
  s.stream = StreamId::kDialog;
  s.t = t;
  s.values[0] = speaking;
  s.values[1] = robot_s;
  s.values[2] = user_s;
  return s;
}

// The rows of a dialog.csv read as sed_stream reads them: a double per field, each value then a
// float (tools/live/csv_rows.cc).
std::vector<Sample> ReadBack(const std::string& text) {
  std::vector<Sample> out;
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    double f[4];
    const char* p = line.data();
    const char* end = line.data() + line.size();
    for (double& v : f) {
      p = std::from_chars(p, end, v).ptr;
      if (p < end && *p == ',') ++p;
    }
    out.push_back(
        Dialog(f[0], static_cast<float>(f[1]), static_cast<float>(f[2]), static_cast<float>(f[3])));
  }
  return out;
}

void ExpectSameSamples(const std::vector<Sample>& a, const std::vector<Sample>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].t, b[i].t) << i;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(a[i].values[k], b[i].values[k]) << i << " " << k;
  }
}

TEST(DialogCsvTest, HeaderIsTheSchemaColumnsAndRowsReadBackBitIdentical) {
  const std::vector<Sample> samples = {
      Dialog(0.1, 1, 0.1f, 0), Dialog(3.7, 1, static_cast<float>(3.7 - 3.507), 0),
      Dialog(12.5, 0, 0, 5.663f), Dialog(1.0 / 3.0, 0, 0, 1.0f / 3.0f)};
  const std::string text = DialogCsvText(samples);
  EXPECT_EQ(text.substr(0, text.find('\n')),
            "timestamp,robot_speaking,robot_speech_duration,user_speech_duration");
  EXPECT_NE(text.find("\n0.1,1,0.1,0\n"), std::string::npos) << text;
  EXPECT_NE(text.find("\n12.5,0,0,5.663\n"), std::string::npos) << text;
  ExpectSameSamples(ReadBack(text), samples);
  EXPECT_EQ(DialogCsvText({}),
            "timestamp,robot_speaking,robot_speech_duration,user_speech_duration\n");
}

// The file synth writes, the converter's output and predict's own DIALOG samples of the folder
// are one and the same, in both definitions.
TEST(DialogCsvTest, SynthAndConverterWritePredictsDialogSamples) {
  SynthOptions o;
  o.interactions = 2;
  o.duration_scale = 0.05;
  o.threads = 1;
  const fs::path corpus = TempDir("synth");
  ASSERT_TRUE(WriteSynthCorpus(o, corpus.string(), nullptr).ok());
  for (DialogFeatures d : {DialogFeatures::kTurnElapsed, DialogFeatures::kUtteranceDuration}) {
    SCOPED_TRACE(DialogFeaturesName(d));
    CorpusOptions options;
    options.dialog = d;
    auto loaded = LoadInteractionSamples(corpus.string(), "u0002", options);
    ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
    std::vector<Sample> predicts;
    for (const Sample& s : loaded->samples)
      if (s.stream == StreamId::kDialog) predicts.push_back(s);
    ASSERT_FALSE(predicts.empty());

    DialogCsvSource source;
    source.interaction_dir = (corpus / "u0002").string();
    source.dialog = d;
    auto rows = DeriveDialogCsv(source);
    ASSERT_TRUE(rows.ok()) << rows.status().ToString();
    ExpectSameSamples(rows->samples, predicts);
    // The same ELAN file named, over the folder's span: the same rows.
    source.eaf = (corpus / "u0002" / "annotator1.eaf").string();
    auto named = DeriveDialogCsv(source);
    ASSERT_TRUE(named.ok()) << named.status().ToString();
    ExpectSameSamples(named->samples, predicts);

    const fs::path out = corpus / ("dialog_" + std::string(DialogFeaturesName(d)) + ".csv");
    ASSERT_TRUE(WriteDialogCsv(source, out.string()).ok());
    ExpectSameSamples(ReadBack(ReadAll(out)), predicts);
    if (d == DialogFeatures::kTurnElapsed) {
      EXPECT_EQ(ReadAll(out), ReadAll(corpus / "u0002" / "dialog.csv"));
    }
  }
  fs::remove_all(corpus);
}

TEST(DialogCsvTest, AnElanFileAloneIsReadOverItsInteractionTier) {
  SynthOptions o;
  o.interactions = 1;
  o.duration_scale = 0.05;
  const fs::path dir = TempDir("eaf");
  const SynthInteraction x = SimulateInteraction(o, 0);
  const fs::path eaf = dir / "a.eaf";
  ASSERT_TRUE(WriteFileAtomically(eaf.string(), SynthEafText(x, 0)).ok());
  DialogCsvSource source;
  source.eaf = eaf.string();
  auto rows = DeriveDialogCsv(source);
  ASSERT_TRUE(rows.ok()) << rows.status().ToString();
  ASSERT_FALSE(rows->samples.empty());
  // 10 Hz from the first tenth of a second in the Interaction segment to its end.
  EXPECT_GE(rows->samples.front().t, x.annotators_interaction[0].front().start - 1e-3);
  EXPECT_LT(rows->samples.front().t, x.annotators_interaction[0].front().start + 0.1);
  EXPECT_EQ(rows->eaf, eaf.string());
  fs::remove_all(dir);
}

TEST(DialogCsvTest, BadInputIsNamedWithWhatWasExpected) {
  const fs::path dir = TempDir("bad");
  // An annotator's file without TurnTalk: the file and the tiers it has.
  const fs::path eaf = dir / "no_turns.eaf";
  ASSERT_TRUE(WriteFileAtomically(
                  eaf.string(),
                  "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ANNOTATION_DOCUMENT FORMAT=\"3.0\" "
                  "VERSION=\"3.0\">\n  <HEADER TIME_UNITS=\"milliseconds\"/>\n  <TIME_ORDER/>\n"
                  "  <TIER LINGUISTIC_TYPE_REF=\"lt\" TIER_ID=\"Interaction\"/>\n"
                  "  <TIER LINGUISTIC_TYPE_REF=\"lt\" TIER_ID=\"Engagement\"/>\n"
                  "  <LINGUISTIC_TYPE LINGUISTIC_TYPE_ID=\"lt\" TIME_ALIGNABLE=\"true\"/>\n"
                  "</ANNOTATION_DOCUMENT>\n")
                  .ok());
  DialogCsvSource source;
  source.eaf = eaf.string();
  auto rows = DeriveDialogCsv(source);
  ASSERT_FALSE(rows.ok());
  EXPECT_EQ(rows.status().message(), eaf.string() +
                                         ": no TurnTalk tier (tiers found: Interaction, "
                                         "Engagement): expected a TurnTalk tier of Robot / User "
                                         "turns");
  // A folder whose annotator files have none (here: no annotator file at all).
  fs::create_directories(dir / "u0009");
  source.eaf.clear();
  source.interaction_dir = (dir / "u0009").string();
  rows = DeriveDialogCsv(source);
  ASSERT_FALSE(rows.ok());
  EXPECT_NE(rows.status().message().find("u0009: neither annotator1.eaf nor annotator2.eaf has a "
                                         "TurnTalk tier"),
            std::string::npos)
      << rows.status().message();
  // corpus synth's case: no turn, no row, a header only.
  source.allow_no_turns = true;
  rows = DeriveDialogCsv(source);
  ASSERT_TRUE(rows.ok()) << rows.status().ToString();
  EXPECT_TRUE(rows->samples.empty());
  EXPECT_TRUE(rows->no_turns);
  EXPECT_EQ(rows->notes.size(), 1u);
  source.allow_no_turns = false;
  // An ELAN file that is not XML: the file and line.
  const fs::path text = dir / "robot.csv";
  ASSERT_TRUE(WriteFileAtomically(text.string(), "timestamp,sonar_front\n0.1,1.0\n").ok());
  source.interaction_dir.clear();
  source.eaf = text.string();
  rows = DeriveDialogCsv(source);
  ASSERT_FALSE(rows.ok());
  EXPECT_EQ(rows.status().message().rfind(text.string() + ":", 0), 0u) << rows.status().message();
  // The output folder is checked before any work.
  Status out = CheckOutputPath((dir / "missing" / "dialog.csv").string());
  EXPECT_FALSE(out.ok());
  EXPECT_NE(out.message().find((dir / "missing").string() + " does not exist"), std::string::npos)
      << out.message();
  EXPECT_TRUE(CheckOutputPath((dir / "dialog.csv").string()).ok());
  out = CheckOutputPath(dir.string());
  EXPECT_NE(out.message().find("it is a folder"), std::string::npos) << out.message();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace sed
