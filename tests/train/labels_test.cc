#include "sedmon/labels.h"

#include <gtest/gtest.h>

#include <cmath>

#include "dialog.h"
#include "sedmon/corpus.h"
#include "sedmon/elan.h"

namespace sed {
namespace {

// A small hand-made EAF 3.0 document: `tiers` is "TierName:start-end=Value,...;..." in ms.
std::string Eaf(
    const std::vector<std::pair<std::string, std::vector<std::tuple<int, int, std::string>>>>&
        tiers) {
  std::string slots, body;
  int ts = 0, id = 0;
  for (const auto& [name, segs] : tiers) {
    body += "  <TIER LINGUISTIC_TYPE_REF=\"lt\" TIER_ID=\"" + name + "\">\n";
    for (const auto& [s, e, v] : segs) {
      slots += "    <TIME_SLOT TIME_SLOT_ID=\"ts" + std::to_string(++ts) + "\" TIME_VALUE=\"" +
               std::to_string(s) + "\"/>\n";
      slots += "    <TIME_SLOT TIME_SLOT_ID=\"ts" + std::to_string(++ts) + "\" TIME_VALUE=\"" +
               std::to_string(e) + "\"/>\n";
      body += "    <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID=\"a" + std::to_string(++id) +
              "\" TIME_SLOT_REF1=\"ts" + std::to_string(ts - 1) + "\" TIME_SLOT_REF2=\"ts" +
              std::to_string(ts) + "\"><ANNOTATION_VALUE>" + v +
              "</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>\n";
    }
    body += "  </TIER>\n";
  }
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ANNOTATION_DOCUMENT FORMAT=\"3.0\" "
         "VERSION=\"3.0\">\n  <HEADER TIME_UNITS=\"milliseconds\"/>\n  <TIME_ORDER>\n" +
         slots + "  </TIME_ORDER>\n" + body +
         "  <LINGUISTIC_TYPE LINGUISTIC_TYPE_ID=\"lt\" TIME_ALIGNABLE=\"true\"/>\n"
         "</ANNOTATION_DOCUMENT>\n";
}

Annotation Parse(const std::string& xml) {
  auto doc = ParseElan(xml, "test.eaf");
  EXPECT_TRUE(doc.ok()) << doc.status().ToString();
  auto a = AnnotationFromElan(*doc);
  EXPECT_TRUE(a.ok()) << a.status().ToString();
  return a.ok() ? *a : Annotation{};
}

// Blocks 0..count-1 of one annotator.
std::vector<int8_t> Labels(const std::string& xml, int count, bool merge = false) {
  LabelOptions o;
  o.merge_short_gaps = merge;
  return AnnotatorBlockLabels(Parse(xml), nullptr, 0, count, o);
}

TEST(LabelsTest, OutsideInteractionIsNotUsable) {
  auto l = Labels(Eaf({{"Interaction", {{1000, 2000, "Mono"}}}, {"Engagement", {}}}), 6);
  EXPECT_EQ(l, (std::vector<int8_t>{-1, -1, 0, 0, -1, -1}));
}

TEST(LabelsTest, SedAndEbdArePositive) {
  auto l = Labels(Eaf({{"Interaction", {{0, 3000, "Multi"}}},
                       {"Engagement", {{500, 1000, "SED"}, {2000, 2500, "EBD"}}}}),
                  6);
  EXPECT_EQ(l, (std::vector<int8_t>{0, 1, 0, 0, 1, 0}));
}

TEST(LabelsTest, TbdIsCutOut) {
  auto l =
      Labels(Eaf({{"Interaction", {{0, 3000, "Mono"}}}, {"Engagement", {{1000, 2000, "TBD"}}}}), 6);
  EXPECT_EQ(l, (std::vector<int8_t>{0, 0, -1, -1, 0, 0}));
}

TEST(LabelsTest, NothingFromTheFirstBreakdownOn) {
  auto l = Labels(Eaf({{"Interaction", {{0, 5000, "Mono"}}},
                       {"Engagement", {{1500, 2000, "BD"}, {3000, 3500, "SED"}}}}),
                  8);
  EXPECT_EQ(l, (std::vector<int8_t>{0, 0, 0, -1, -1, -1, -1, -1}));
}

TEST(LabelsTest, LabelIsReadAtTheBlockCentre) {
  // SED 0.3-0.7 s covers the centre of block 0 (0.25)? no; block 1's centre 0.75? no: neither.
  auto l =
      Labels(Eaf({{"Interaction", {{0, 2000, "Mono"}}}, {"Engagement", {{300, 700, "SED"}}}}), 2);
  EXPECT_EQ(l, (std::vector<int8_t>{0, 0}));
  auto l2 =
      Labels(Eaf({{"Interaction", {{0, 2000, "Mono"}}}, {"Engagement", {{200, 300, "SED"}}}}), 2);
  EXPECT_EQ(l2, (std::vector<int8_t>{1, 0}));
}

// LabelPoint::kEnd reads each block at (b + 1) x 0.5 s: an SED starting at 1.0 s labels block 1
// [0.5, 1.0) at its end, and a segment ending at 1.5 s no longer labels block 2.
TEST(LabelsTest, LabelPointEndReadsTheBlockEnd) {
  const std::string xml =
      Eaf({{"Interaction", {{0, 3000, "Mono"}}}, {"Engagement", {{1000, 1500, "SED"}}}});
  LabelOptions o;
  EXPECT_EQ(AnnotatorBlockLabels(Parse(xml), nullptr, 0, 4, o), (std::vector<int8_t>{0, 0, 1, 0}));
  o.point = LabelPoint::kEnd;
  EXPECT_EQ(AnnotatorBlockLabels(Parse(xml), nullptr, 0, 4, o), (std::vector<int8_t>{0, 1, 0, 0}));
  // The block whose end is the Interaction's end is outside it: half-open segments.
  EXPECT_EQ(AnnotatorBlockLabels(Parse(xml), nullptr, 5, 1, o), (std::vector<int8_t>{-1}));
}

// TbdCut::kSpan cuts everything from the earliest TBD start to the latest TBD end over both
// annotators, for each of them; kSegment only each annotator's own TBD segments.
TEST(LabelsTest, TbdSpanCutsFromTheFirstTbdToTheLastOverBothAnnotators) {
  const Annotation a1 = Parse(Eaf({{"Interaction", {{0, 5000, "Mono"}}},
                                   {"Engagement", {{500, 1000, "TBD"}, {2500, 3000, "SED"}}}}));
  const Annotation a2 =
      Parse(Eaf({{"Interaction", {{0, 5000, "Mono"}}}, {"Engagement", {{3500, 4000, "TBD"}}}}));
  LabelOptions o;
  EXPECT_EQ(AnnotatorBlockLabels(a1, &a2, 0, 10, o),
            (std::vector<int8_t>{0, -1, 0, 0, 0, 1, 0, 0, 0, 0}));
  EXPECT_EQ(AnnotatorBlockLabels(a2, &a1, 0, 10, o),
            (std::vector<int8_t>{0, 0, 0, 0, 0, 0, 0, -1, 0, 0}));
  o.tbd_cut = TbdCut::kSpan;
  const std::vector<int8_t> cut = {0, -1, -1, -1, -1, -1, -1, -1, 0, 0};
  EXPECT_EQ(AnnotatorBlockLabels(a1, &a2, 0, 10, o), cut);
  EXPECT_EQ(AnnotatorBlockLabels(a2, &a1, 0, 10, o), cut);
  // Alone, an annotator's span is its own first-to-last TBD (here one segment).
  EXPECT_EQ(AnnotatorBlockLabels(a2, nullptr, 0, 10, o),
            (std::vector<int8_t>{0, 0, 0, 0, 0, 0, 0, -1, 0, 0}));
}

TEST(LabelsTest, LabelOptionNamesParseBack) {
  for (LabelPoint p : {LabelPoint::kCentre, LabelPoint::kEnd}) {
    EXPECT_EQ(*ParseLabelPoint(LabelPointName(p)), p);
  }
  for (TbdCut c : {TbdCut::kSegment, TbdCut::kSpan}) EXPECT_EQ(*ParseTbdCut(TbdCutName(c)), c);
  EXPECT_NE(ParseLabelPoint("start").status().message().find("centre or end"), std::string::npos);
  EXPECT_NE(ParseTbdCut("all").status().message().find("segment or span"), std::string::npos);
}

// turn-elapsed: 10 Hz, seconds since the turn began, 0 outside one.
TEST(DialogTest, TurnElapsedCountsSecondsSinceTheTurnBegan) {
  const std::vector<Segment> turns = {{1.0, 2.0, "Robot"}, {2.5, 3.0, "User"}};
  auto d = DialogSamples(DialogFeatures::kTurnElapsed, turns, {}, 0.0, 3.0);
  ASSERT_EQ(d.size(), 30u);
  EXPECT_EQ(d[15].values[0], 1.0f);
  EXPECT_NEAR(d[15].values[1], 0.5, 1e-6);
  EXPECT_EQ(d[15].values[2], 0.0f);
  EXPECT_NEAR(d[27].values[2], 0.2, 1e-6);
  EXPECT_EQ(d[27].values[0], 0.0f);
  EXPECT_EQ(d[22].values[0], 0.0f);  // between turns: a sample of zeros
  EXPECT_EQ(d[22].values[1], 0.0f);
}

// utterance-duration: one sample per block inside an utterance, the utterance's whole length,
// its speaker from the TurnTalk turn that holds its start; nothing outside an utterance.
TEST(DialogTest, UtteranceDurationGivesTheWholeUtteranceOncePerBlock) {
  const std::vector<Segment> turns = {{1.0, 3.0, "Robot"}, {4.0, 6.0, "User"}};
  const std::vector<Segment> words = {{1.2, 2.2, "hello there"}, {4.0, 5.5, "hi"}};
  auto d = DialogSamples(DialogFeatures::kUtteranceDuration, turns, words, 0.0, 7.0);
  std::vector<double> t;
  for (const Sample& s : d) t.push_back(s.t);
  EXPECT_EQ(t, (std::vector<double>{1.5, 2.0, 4.0, 4.5, 5.0}));
  EXPECT_EQ(d[0].values[0], 1.0f);
  EXPECT_NEAR(d[0].values[1], 1.0, 1e-6);
  EXPECT_EQ(d[0].values[2], 0.0f);
  EXPECT_EQ(d[2].values[0], 0.0f);
  EXPECT_EQ(d[2].values[1], 0.0f);
  EXPECT_NEAR(d[2].values[2], 1.5, 1e-6);
  // Without a Transcription tier the turns are the utterances.
  auto by_turn = DialogSamples(DialogFeatures::kUtteranceDuration, turns, {}, 0.0, 7.0);
  ASSERT_EQ(by_turn.size(), 8u);
  EXPECT_NEAR(by_turn[0].values[1], 2.0, 1e-6);
  EXPECT_EQ(by_turn[0].t, 1.0);
  // An utterance outside every turn has no speaker: no sample.
  EXPECT_TRUE(
      DialogSamples(DialogFeatures::kUtteranceDuration, {}, {{0.0, 1.0, "?"}}, 0.0, 2.0).empty());
}

TEST(LabelsTest, ShortEngagedGapsMergeOnlyWhenAsked) {
  const std::string xml =
      Eaf({{"Interaction", {{0, 5000, "Mono"}}},
           {"Engagement", {{0, 1000, "SED"}, {1900, 3000, "SED"}, {4200, 5000, "SED"}}}});
  // Gap 1.0-1.9 s (< 1 s) merges; gap 3.0-4.2 s (1.2 s) does not.
  EXPECT_EQ(Labels(xml, 10), (std::vector<int8_t>{1, 1, 0, 0, 1, 1, 0, 0, 1, 1}));
  EXPECT_EQ(Labels(xml, 10, true), (std::vector<int8_t>{1, 1, 1, 1, 1, 1, 0, 0, 1, 1}));
}

TEST(LabelsTest, BlocksAreLabelledOnlyWhereBothAnnotatorsAgree) {
  BlockLabels b = CombineLabels({-1, 0, 1, 1, 0}, {0, 0, 1, 0, -1});
  EXPECT_EQ(b.usable, (std::vector<uint8_t>{0, 1, 1, 1, 0}));
  EXPECT_EQ(b.label, (std::vector<int8_t>{-1, 0, 1, -1, -1}));
}

TEST(LabelsTest, UnknownValuesAndMissingTiersAreErrors) {
  auto doc = ParseElan(
      Eaf({{"Interaction", {{0, 1000, "Mono"}}}, {"Engagement", {{0, 500, "Bored"}}}}), "bad.eaf");
  ASSERT_TRUE(doc.ok());
  Status s = AnnotationFromElan(*doc).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("'Bored' is not one of SED, EBD, TBD, BD"), std::string::npos)
      << s.message();
  EXPECT_NE(s.message().find("bad.eaf:"), std::string::npos) << s.message();
  auto doc2 = ParseElan(Eaf({{"Interaction", {{0, 1000, "Mono"}}}}), "notier.eaf");
  ASSERT_TRUE(doc2.ok());
  Status s2 = AnnotationFromElan(*doc2).status();
  EXPECT_NE(s2.message().find("no tier 'Engagement' (tiers found: Interaction)"), std::string::npos)
      << s2.message();
}

TEST(LabelsTest, KappaAgainstAHandComputedExample) {
  // 10 blocks: both SED on 2, both engaged on 6, disagree on 2 (one each way).
  std::vector<int8_t> a = {1, 1, 1, 0, 0, 0, 0, 0, 0, 0};
  std::vector<int8_t> b = {1, 1, 0, 1, 0, 0, 0, 0, 0, 0};
  // p_o = 0.8; p_a = p_b = 0.3; p_e = 0.09 + 0.49 = 0.58; kappa = 0.22 / 0.42.
  KappaResult k = CohensKappa(a, b);
  EXPECT_EQ(k.n, 10);
  EXPECT_NEAR(k.observed, 0.8, 1e-12);
  EXPECT_NEAR(k.expected, 0.58, 1e-12);
  EXPECT_NEAR(k.kappa, 0.22 / 0.42, 1e-12);
  a.push_back(-1);  // positions where one is not usable are left out
  b.push_back(1);
  EXPECT_EQ(CohensKappa(a, b).n, 10);
  EXPECT_TRUE(std::isnan(CohensKappa({1, 1}, {1, 1}).kappa));
}

// Overlaps ValidateAnnotation accepts are notes: a TBD over a SED, two Robot turns; a Robot turn
// over a User turn (the user barges in) is not one.
TEST(LabelsTest, AcceptedOverlapsAreNotes) {
  const Annotation a =
      Parse(Eaf({{"Interaction", {{0, 9000, "Mono"}}},
                 {"Engagement", {{1000, 3000, "TBD"}, {2000, 4000, "SED"}}},
                 {"TurnTalk", {{0, 2000, "Robot"}, {1500, 2500, "Robot"}, {2400, 3000, "User"}}}}));
  ASSERT_TRUE(ValidateAnnotation(a).ok());
  const std::vector<std::string> notes = AnnotationNotes(a);
  ASSERT_EQ(notes.size(), 2u);
  EXPECT_EQ(notes[0].rfind("test.eaf: tier Engagement: TBD [1.000 s, 3.000 s] (line ", 0), 0u)
      << notes[0];
  EXPECT_NE(notes[0].find("overlaps SED [2.000 s, 4.000 s]"), std::string::npos) << notes[0];
  EXPECT_EQ(notes[1].rfind("test.eaf: tier TurnTalk: Robot [0.000 s, 2.000 s]", 0), 0u) << notes[1];
}

TEST(LabelsTest, OverlappingEngagementSegmentsOtherThanTbdOverSedAreErrors) {
  auto doc = ParseElan(
      Eaf({{"Interaction", {{0, 9000, "Mono"}}},
           {"Engagement", {{1000, 3000, "SED"}, {3000, 4000, "BD"}, {3500, 5000, "TBD"}}}}),
      "test.eaf");
  ASSERT_TRUE(doc.ok());
  auto a = AnnotationFromElan(*doc);
  ASSERT_FALSE(a.ok());  // SED then BD touch (half-open): fine; BD and TBD overlap: not
  EXPECT_NE(a.status().message().find("segment TBD [3.500 s, 5.000 s]"), std::string::npos)
      << a.status().ToString();
  EXPECT_NE(a.status().message().find("overlaps segment BD [3.000 s, 4.000 s]"), std::string::npos)
      << a.status().ToString();
}

}  // namespace
}  // namespace sed
