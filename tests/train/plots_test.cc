#include "sedmon/plots.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>
#include <vector>

namespace sed {
namespace {

namespace fs = std::filesystem;

std::string TmpDir(const std::string& name) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "plots" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

// Pixels of exactly this BGR colour (lines are anti-aliased at their edges, not at their core, and
// the legend swatches are drawn without anti-aliasing).
int CountColour(const cv::Mat& img, const std::array<uint8_t, 3>& bgr) {
  int n = 0;
  for (int r = 0; r < img.rows; ++r)
    for (int c = 0; c < img.cols; ++c) {
      const cv::Vec3b p = img.at<cv::Vec3b>(r, c);
      n += p[0] == bgr[0] && p[1] == bgr[1] && p[2] == bgr[2];
    }
  return n;
}

NamedSeries Series(const std::string& name, double base) {
  return {name, {base, base + 0.01, base + 0.02}, {0.02, 0.02, 0.02}, {}};
}

// A model keeps its colour whatever the other models of a picture: LSTM alone and LSTM as the
// fourth of four draw the same pixels' colour, and a picture without LR has none of LR's colour.
TEST(PlotsTest, AModelHasOneColourInEveryPicture) {
  const std::string dir = TmpDir("colours");
  const std::vector<std::string> x = {"0", "1", "2"};
  ASSERT_TRUE(PlotLines({Series("lstm", 0.6)}, x, "eta", "y", "alone", dir + "/a.png").ok());
  ASSERT_TRUE(
      PlotLines({Series("lr", 0.5), Series("dnn", 0.55), Series("gru", 0.58), Series("lstm", 0.6)},
                x, "eta", "y", "four", dir + "/b.png")
          .ok());
  const cv::Mat a = cv::imread(dir + "/a.png"), b = cv::imread(dir + "/b.png");
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_GT(CountColour(a, ModelColour("lstm")), 100);
  EXPECT_GT(CountColour(b, ModelColour("lstm")), 100);
  EXPECT_EQ(CountColour(a, ModelColour("lr")), 0);
  EXPECT_GT(CountColour(b, ModelColour("lr")), 100);
  // The same for ROC curves.
  const std::vector<RocPoint> roc = {{0, 0, 1}, {0.3, 0.7, 0.5}, {1, 1, 0}};
  ASSERT_TRUE(PlotRocCurves({{"lstm", roc, 0.7}}, "roc", dir + "/c.png").ok());
  const cv::Mat c = cv::imread(dir + "/c.png");
  EXPECT_GT(CountColour(c, ModelColour("lstm")), 100);
  EXPECT_EQ(CountColour(c, ModelColour("lr")), 0);
}

TEST(PlotsTest, ModelsAndBaselinesHaveDistinctColours) {
  std::set<std::array<uint8_t, 3>> colours;
  for (const char* m : {"lr", "dnn", "gru", "lstm", "chance", "time", "best_feature", "means_lr"})
    colours.insert(ModelColour(m));
  EXPECT_EQ(colours.size(), 8u);
  EXPECT_EQ(colours.count(ModelColour("some other name")), 0u);
}

// Figure 4's eta axis printed 0 and 5 twice: numeric ticks at both ends of the index axis under
// the eta labels. Every label is printed once, and the y ticks read differently from each other
// even over a narrow range.
TEST(PlotsTest, EachTickLabelOnce) {
  const std::vector<std::string> eta = {"0", "1", "2", "3", "4", "5"};
  const LinesTicks t = LinesTickLabels({Series("lstm", 0.7)}, eta);
  EXPECT_EQ(t.x, eta);
  std::multiset<std::string> all(t.x.begin(), t.x.end());
  for (const std::string& s : all) EXPECT_EQ(all.count(s), 1u) << s;
  const LinesTicks narrow =
      LinesTickLabels({{"lr", {0.70001, 0.70002}, {}, {}}}, std::vector<std::string>{"0", "1"});
  ASSERT_EQ(narrow.y.size(), 6u);
  EXPECT_EQ(std::set<std::string>(narrow.y.begin(), narrow.y.end()).size(), 6u);
}

// The bars fit in the axis: the y range covers mean +- the larger sd.
TEST(PlotsTest, ErrorBarsFitInTheAxis) {
  const LinesTicks t = LinesTickLabels({{"lstm", {0.7, 0.72}, {0.05, 0.01}, {0.01, 0.2}}},
                                       std::vector<std::string>{"0", "1"});
  EXPECT_LE(t.y_lo, 0.65);
  EXPECT_GE(t.y_hi, 0.92);
}

TEST(PlotsTest, CaptionIsBuiltFromTheReport) {
  const nlohmann::json synthetic = {{"corpus", {{"name", "full"}, {"synthetic", true}}},
                                    {"protocol", "paper"},
                                    {"seeds_count", 5}};
  EXPECT_EQ(PlotCaption(CaptionFactsOfCv(synthetic)), "synthetic corpus, protocol paper, 5 seeds");
  const nlohmann::json real = {{"corpus", {{"name", "ue-hri"}, {"synthetic", nullptr}}},
                               {"protocol", "sedmon"},
                               {"seeds_count", 1}};
  EXPECT_EQ(PlotCaption(CaptionFactsOfCv(real)), "corpus ue-hri, protocol sedmon, 1 seed");
  EXPECT_EQ(PlotCaption(CaptionFactsOfCv(nlohmann::json::object())),
            "corpus not recorded, protocol not recorded, 1 seed");
  CaptionFacts mixed{{synthetic["corpus"], real["corpus"]}, {"paper"}, 1, 5};
  EXPECT_EQ(PlotCaption(mixed), "synthetic corpus + corpus ue-hri, protocol paper, 1-5 seeds");
}

// The caption is on the image: a strip under the picture, in the caption's grey.
TEST(PlotsTest, CaptionIsDrawnUnderThePicture) {
  const std::string dir = TmpDir("caption");
  const std::vector<std::string> x = {"0", "1", "2"};
  ASSERT_TRUE(PlotLines({Series("lstm", 0.6)}, x, "eta", "y", "t", dir + "/plain.png").ok());
  ASSERT_TRUE(PlotLines({Series("lstm", 0.6)}, x, "eta", "y", "t", dir + "/captioned.png",
                        "synthetic corpus, protocol paper, 5 seeds")
                  .ok());
  const cv::Mat plain = cv::imread(dir + "/plain.png"), cap = cv::imread(dir + "/captioned.png");
  ASSERT_GT(cap.rows, plain.rows);
  // The strip under the picture holds text: dark (anti-aliased) pixels.
  const cv::Mat strip = cap(cv::Rect(0, plain.rows + 1, cap.cols, cap.rows - plain.rows - 1));
  cv::Mat grey;
  cv::extractChannel(strip, grey, 0);
  EXPECT_GT(cv::countNonZero(grey < 160), 50);
}

// The metric key "accuracy" of the reports is the accuracy on class-balanced test sets, i.e. the
// balanced accuracy (the mean of the two recalls): what the pictures call it.
TEST(PlotsTest, AccuracyKeyIsTheBalancedAccuracy) {
  EXPECT_EQ(MetricDisplayName("accuracy"), "balanced accuracy");
  // 10 SED windows (8 found), 90 engaged (45 right): balanced accuracy (0.8 + 0.5) / 2 = 0.65;
  // the plain accuracy would be 0.53.
  std::vector<float> p;
  std::vector<int8_t> y;
  for (int i = 0; i < 10; ++i) p.push_back(i < 8 ? 0.9f : 0.1f), y.push_back(1);
  for (int i = 0; i < 90; ++i) p.push_back(i < 45 ? 0.1f : 0.9f), y.push_back(0);
  const BalancedResult r = BalancedEvaluation(p, y, 0.5, TieRule::kSed, /*draws=*/4000, /*seed=*/1);
  EXPECT_NEAR(r.accuracy, ConfusionAt(p, y, 0.5, TieRule::kSed).BalancedAccuracy(), 0.01);
  EXPECT_NEAR(r.accuracy, 0.65, 0.01);
}

}  // namespace
}  // namespace sed
