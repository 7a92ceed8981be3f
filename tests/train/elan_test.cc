#include "sedmon/elan.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "sedmon/stream_csv.h"

namespace sed {
namespace {

using ::testing::HasSubstr;

const std::string kRealEaf = std::string(SED_FIXTURES_DIR) + "/elan_2.8_sample.eaf";
const std::string kDataDir = std::string(SED_TEST_DATA_DIR) + "/elan/";

std::string Read(const std::string& path) {
  StatusOr<std::string> text = ReadWholeFile(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  return text.ok() ? *text : std::string();
}

// 1-based line of the first occurrence of `needle` in `text`.
int LineOf(const std::string& text, const std::string& needle) {
  const size_t pos = text.find(needle);
  EXPECT_NE(pos, std::string::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + pos, '\n'));
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

const ElanTier& Tier(const ElanDocument& doc, const std::string& id) {
  const ElanTier* t = doc.FindTier(id);
  EXPECT_NE(t, nullptr) << id;
  static const ElanTier kEmpty;
  return t ? *t : kEmpty;
}

TEST(ElanTest, RealFileTiersAndCounts) {
  // Counts from grep: 6 "<TIER ", 4788 "<ALIGNABLE_ANNOTATION ", 3990 "<REF_ANNOTATION ".
  StatusOr<ElanDocument> doc = ReadElanFile(kRealEaf);
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(doc->format, "2.8");
  ASSERT_EQ(doc->tiers.size(), 6u);
  const char* ids[] = {"text",     "words-timesub", "words-symsub",
                       "gestures", "gest_included", "words-pos"};
  const size_t counts[] = {399, 1995, 1995, 1197, 1197, 1995};
  const bool refs[] = {false, false, true, false, false, true};
  size_t total_alignable = 0, total_ref = 0;
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(doc->tiers[i].id, ids[i]);
    EXPECT_EQ(doc->tiers[i].annotations.size(), counts[i]) << ids[i];
    EXPECT_EQ(doc->tiers[i].is_reference, refs[i]) << ids[i];
    (refs[i] ? total_ref : total_alignable) += doc->tiers[i].annotations.size();
  }
  EXPECT_EQ(total_alignable, 4788u);
  EXPECT_EQ(total_ref, 3990u);
  EXPECT_EQ(Tier(*doc, "words-pos").parent_ref, "words-symsub");
  EXPECT_EQ(Tier(*doc, "words-pos").linguistic_type, "pos");
  EXPECT_EQ(doc->FindTier("nope"), nullptr);

  for (const ElanTier& t : doc->tiers) {
    for (size_t k = 0; k < t.annotations.size(); ++k) {
      EXPECT_LE(t.annotations[k].start, t.annotations[k].end) << t.id << " " << k;
      if (k > 0) {
        EXPECT_LE(t.annotations[k - 1].start, t.annotations[k].start) << t.id;
      }
    }
  }
}

TEST(ElanTest, RealFileTimesValuesAndLines) {
  const std::string text = Read(kRealEaf);
  StatusOr<ElanDocument> doc = ParseElan(text, "real.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  const ElanTier& words = Tier(*doc, "words-timesub");
  const ElanAnnotation& a400 = words.annotations[0];
  EXPECT_EQ(a400.id, "a400");
  EXPECT_DOUBLE_EQ(a400.start, 2.0);
  EXPECT_DOUBLE_EQ(a400.end, 2.47);
  EXPECT_EQ(a400.value, "The");
  EXPECT_EQ(a400.line, LineOf(text, "ANNOTATION_ID=\"a400\""));
  // a410..a414 subdivide a3 (ts38 = 8000 .. ts55 = 11000) through unaligned ts39..ts42.
  for (int k = 0; k < 5; ++k) {
    const ElanAnnotation& a = words.annotations[10 + k];
    EXPECT_EQ(a.id, "a" + std::to_string(410 + k));
    EXPECT_NEAR(a.start, 8.0 + 0.6 * k, 1e-9) << a.id;
    EXPECT_NEAR(a.end, 8.6 + 0.6 * k, 1e-9) << a.id;
  }
  const ElanTier& gestures = Tier(*doc, "gestures");
  EXPECT_EQ(gestures.annotations[0].id, "a4390");
  EXPECT_DOUBLE_EQ(gestures.annotations[0].start, 1.8);
  EXPECT_DOUBLE_EQ(gestures.annotations[0].end, 2.4);
  EXPECT_EQ(gestures.annotations[0].value, "prep");
  // words-pos -> words-symsub -> text: a6785 -> a2396 -> a1 (ts2 = 2000 .. ts19 = 5000).
  const ElanTier& pos = Tier(*doc, "words-pos");
  const ElanAnnotation* a6785 = nullptr;
  for (const auto& a : pos.annotations) {
    if (a.id == "a6785") a6785 = &a;
  }
  ASSERT_NE(a6785, nullptr);
  EXPECT_DOUBLE_EQ(a6785->start, 2.0);
  EXPECT_DOUBLE_EQ(a6785->end, 5.0);
  EXPECT_EQ(a6785->value, "adj");
}

TEST(ElanTest, RealFileEmptyValueTakesMultilingualCvEntry) {
  std::string text = Read(kRealEaf);
  const std::string a6785 =
      "ANNOTATION_ID=\"a6785\" ANNOTATION_REF=\"a2396\" CVE_REF=\"cveid6\" EXT_REF=\"er3\">\n"
      "                <ANNOTATION_VALUE>adj</ANNOTATION_VALUE>";
  text = Replace(text, a6785,
                 "ANNOTATION_ID=\"a6785\" ANNOTATION_REF=\"a2396\" CVE_REF=\"cveid6\">\n"
                 "                <ANNOTATION_VALUE></ANNOTATION_VALUE>");
  auto value_of = [](const ElanDocument& doc) {
    for (const auto& a : doc.FindTier("words-pos")->annotations) {
      if (a.id == "a6785") return a.value;
    }
    return std::string("<absent>");
  };
  StatusOr<ElanDocument> doc = ParseElan(text, "real.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(value_of(*doc), "adj");  // tier LANG_REF="eng"
  text =
      Replace(text, "LINGUISTIC_TYPE_REF=\"pos\"", "LANG_REF=\"nld\" LINGUISTIC_TYPE_REF=\"pos\"");
  text = Replace(text, "<TIER LANG_REF=\"eng\" LANG_REF=\"nld\"", "<TIER LANG_REF=\"nld\"");
  doc = ParseElan(text, "real.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(value_of(*doc), "bn");
}

TEST(ElanTest, SmallValidFile) {
  StatusOr<ElanDocument> doc = ReadElanFile(kDataDir + "small_valid.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(doc->format, "3.0");
  ASSERT_EQ(doc->tiers.size(), 4u);
  const ElanTier& inter = Tier(*doc, "Interaction");
  EXPECT_EQ(inter.annotator, "a1");
  EXPECT_EQ(inter.participant, "P01");
  ASSERT_EQ(inter.annotations.size(), 1u);
  EXPECT_DOUBLE_EQ(inter.annotations[0].start, 1.0);
  EXPECT_DOUBLE_EQ(inter.annotations[0].end, 5.0);
  EXPECT_EQ(inter.annotations[0].value, "Mono");

  const ElanTier& eng = Tier(*doc, "Engagement");  // written out of order, values from the CV
  ASSERT_EQ(eng.annotations.size(), 2u);
  EXPECT_EQ(eng.annotations[0].id, "a2");
  EXPECT_EQ(eng.annotations[0].value, "SED");
  EXPECT_DOUBLE_EQ(eng.annotations[0].start, 1.5);
  EXPECT_DOUBLE_EQ(eng.annotations[0].end, 2.25);
  EXPECT_EQ(eng.annotations[1].value, "EBD");

  const ElanTier& tr = Tier(*doc, "Transcription");
  EXPECT_TRUE(tr.is_reference);
  EXPECT_EQ(tr.parent_ref, "TurnTalk");
  ASSERT_EQ(tr.annotations.size(), 1u);
  EXPECT_EQ(tr.annotations[0].value, "hello there");
  EXPECT_DOUBLE_EQ(tr.annotations[0].start, 1.5);
  EXPECT_DOUBLE_EQ(tr.annotations[0].end, 3.0);
}

TEST(ElanTest, UnalignedSlotsReferencesAndCvEntry) {
  StatusOr<ElanDocument> doc = ReadElanFile(kDataDir + "unaligned_ref_cv.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(doc->format, "2.7");
  // words subdivide utt [1000, 2200] through unaligned ts2, ts3: thirds along the chain, not the
  // TIME_ORDER neighbours (ts1 = ts4 = 1000, which would give zero-length words).
  const ElanTier& words = Tier(*doc, "words");
  ASSERT_EQ(words.annotations.size(), 3u);
  const double bounds[] = {1.0, 1.4, 1.8, 2.2};
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(words.annotations[k].start, bounds[k], 1e-12) << k;
    EXPECT_NEAR(words.annotations[k].end, bounds[k + 1], 1e-12) << k;
  }
  // loose: ts6 sits between ts5 = 2200 and ts7 = 3000 in TIME_ORDER; ts8 is after the last aligned.
  const ElanTier& loose = Tier(*doc, "loose");
  ASSERT_EQ(loose.annotations.size(), 1u);
  EXPECT_NEAR(loose.annotations[0].start, 2.6, 1e-12);
  EXPECT_NEAR(loose.annotations[0].end, 3.0, 1e-12);

  const ElanTier& pos = Tier(*doc, "pos");
  ASSERT_EQ(pos.annotations.size(), 2u);
  EXPECT_EQ(pos.annotations[0].id, "p1");           // sorted by start
  EXPECT_EQ(pos.annotations[0].value, "override");  // a written value wins over the CV
  EXPECT_EQ(pos.annotations[1].id, "p2");
  EXPECT_EQ(pos.annotations[1].value, "num");  // EAF 2.7 CV_ENTRY text
  EXPECT_NEAR(pos.annotations[1].start, 1.4, 1e-12);
  EXPECT_NEAR(pos.annotations[1].end, 1.8, 1e-12);
  const ElanTier& gloss = Tier(*doc, "gloss");  // gloss -> pos -> words
  ASSERT_EQ(gloss.annotations.size(), 1u);
  EXPECT_NEAR(gloss.annotations[0].start, 1.4, 1e-12);
  EXPECT_NEAR(gloss.annotations[0].end, 1.8, 1e-12);
  EXPECT_TRUE(gloss.is_reference);
}

TEST(ElanTest, NoAlignedSlotAtAllGivesZero) {
  const std::string xml =
      "<ANNOTATION_DOCUMENT FORMAT=\"3.0\"><TIME_ORDER><TIME_SLOT TIME_SLOT_ID=\"a\"/>"
      "<TIME_SLOT TIME_SLOT_ID=\"b\"/></TIME_ORDER><TIER TIER_ID=\"t\"><ANNOTATION>"
      "<ALIGNABLE_ANNOTATION ANNOTATION_ID=\"x\" TIME_SLOT_REF1=\"a\" TIME_SLOT_REF2=\"b\">"
      "<ANNOTATION_VALUE>v</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION></TIER>"
      "</ANNOTATION_DOCUMENT>";
  StatusOr<ElanDocument> doc = ParseElan(xml, "x.eaf");
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(doc->tiers[0].annotations[0].start, 0.0);
  EXPECT_EQ(doc->tiers[0].annotations[0].end, 0.0);
}

struct ErrorCase {
  const char* name;
  const char* from;  // replaced in small_valid.eaf
  const char* to;
  const char* message;  // expected in the error
  const char* line_of;  // the error's line is the line of this text in the mutated file
};

class ElanErrorTest : public ::testing::TestWithParam<ErrorCase> {};

TEST_P(ElanErrorTest, NamesSourceLineAndProblem) {
  const ErrorCase& c = GetParam();
  const std::string text = Replace(Read(kDataDir + "small_valid.eaf"), c.from, c.to);
  StatusOr<ElanDocument> doc = ParseElan(text, "bad.eaf");
  ASSERT_FALSE(doc.ok()) << c.name;
  EXPECT_EQ(doc.status().code(), StatusCode::kInvalidArgument);
  const std::string where = "bad.eaf:" + std::to_string(LineOf(text, c.line_of)) + ": ";
  EXPECT_THAT(doc.status().message(), HasSubstr(where)) << doc.status().message();
  EXPECT_THAT(doc.status().message(), HasSubstr(c.message)) << doc.status().message();
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ElanErrorTest,
    ::testing::Values(
        ErrorCase{"missing_ref1", "ANNOTATION_ID=\"a4\" TIME_SLOT_REF1=\"ts3\"",
                  "ANNOTATION_ID=\"a4\"",
                  "ALIGNABLE_ANNOTATION ANNOTATION_ID=\"a4\" in TIER \"TurnTalk\": missing "
                  "attribute TIME_SLOT_REF1",
                  "ANNOTATION_ID=\"a4\""},
        ErrorCase{"unknown_slot",
                  "TIME_SLOT_REF2=\"ts5\">\n                <ANNOTATION_VALUE>Robot",
                  "TIME_SLOT_REF2=\"ts99\">\n                <ANNOTATION_VALUE>Robot",
                  "TIME_SLOT_REF2 \"ts99\" is not a TIME_SLOT of TIME_ORDER", "\"ts99\""},
        ErrorCase{"end_before_start", "TIME_SLOT_ID=\"ts2\" TIME_VALUE=\"5000\"",
                  "TIME_SLOT_ID=\"ts2\" TIME_VALUE=\"500\"",
                  "ANNOTATION_ID=\"a1\" in TIER \"Interaction\": ends before it starts",
                  "ANNOTATION_ID=\"a1\""},
        ErrorCase{"malformed_xml", "<ANNOTATION_VALUE>Mono</ANNOTATION_VALUE>",
                  "<ANNOTATION_VALUE>Mono</ANNOTATION_VALU>",
                  "malformed XML: ", "</ANNOTATION_VALU>"},
        ErrorCase{"bad_time_value", "TIME_VALUE=\"2250\"", "TIME_VALUE=\"22x\"",
                  "TIME_SLOT TIME_SLOT_ID=\"ts4\": TIME_VALUE \"22x\": expected a non-negative",
                  "\"22x\""},
        ErrorCase{"negative_time_value", "TIME_VALUE=\"2250\"", "TIME_VALUE=\"-1\"",
                  "expected a non-negative number of milliseconds", "\"-1\""},
        ErrorCase{"duplicate_slot", "TIME_SLOT_ID=\"ts6\"", "TIME_SLOT_ID=\"ts5\"",
                  "duplicate TIME_SLOT_ID", "TIME_VALUE=\"4000\""},
        ErrorCase{"time_units", "TIME_UNITS=\"milliseconds\"", "TIME_UNITS=\"PAL-frames\"",
                  "TIME_UNITS \"PAL-frames\" is not supported", "<HEADER"},
        ErrorCase{"unknown_ref", "ANNOTATION_REF=\"a4\"", "ANNOTATION_REF=\"a42\"",
                  "ANNOTATION_REF \"a42\" is not an annotation", "ANNOTATION_REF=\"a42\""},
        ErrorCase{"self_ref_cycle", "ANNOTATION_REF=\"a4\"", "ANNOTATION_REF=\"a5\"",
                  "cycle of ANNOTATION_REF", "ANNOTATION_REF=\"a5\""},
        ErrorCase{"duplicate_annotation_id", "ANNOTATION_ID=\"a3\"", "ANNOTATION_ID=\"a1\"",
                  "duplicate ANNOTATION_ID", "CVE_REF=\"cve_ebd\""},
        ErrorCase{"missing_tier_id", "TIER_ID=\"TurnTalk\"", "", "TIER: missing attribute TIER_ID",
                  "<TIER LINGUISTIC_TYPE_REF=\"default\" >"},
        ErrorCase{"duplicate_tier_id", "TIER_ID=\"TurnTalk\"", "TIER_ID=\"Interaction\"",
                  "duplicate TIER_ID",
                  "<TIER LINGUISTIC_TYPE_REF=\"default\" TIER_ID=\"Interaction\">"},
        ErrorCase{"unexpected_annotation_element", "<REF_ANNOTATION ANNOTATION_ID=\"a5\"",
                  "<FOO_ANNOTATION ANNOTATION_ID=\"a5\"/><REF_ANNOTATION ANNOTATION_ID=\"a6\"",
                  "unexpected element FOO_ANNOTATION", "<FOO_ANNOTATION"},
        ErrorCase{"missing_annotation_ref", "ANNOTATION_REF=\"a4\"", "",
                  "missing attribute ANNOTATION_REF", "ANNOTATION_ID=\"a5\""}),
    [](const ::testing::TestParamInfo<ErrorCase>& info) { return std::string(info.param.name); });

TEST(ElanTest, TransitiveCycleIsAnError) {
  std::string text = Read(kDataDir + "unaligned_ref_cv.eaf");
  text = Replace(text, "ANNOTATION_ID=\"p2\" ANNOTATION_REF=\"w2\"",
                 "ANNOTATION_ID=\"p2\" ANNOTATION_REF=\"g2\"");
  StatusOr<ElanDocument> doc = ParseElan(text, "cycle.eaf");
  ASSERT_FALSE(doc.ok());
  EXPECT_THAT(doc.status().message(), HasSubstr("cycle of ANNOTATION_REF"));
  EXPECT_THAT(doc.status().message(), HasSubstr("cycle.eaf:"));
}

TEST(ElanTest, NotAnEafFile) {
  StatusOr<ElanDocument> doc = ParseElan("<?xml version=\"1.0\"?>\n<html/>", "page.html");
  ASSERT_FALSE(doc.ok());
  EXPECT_THAT(doc.status().message(), HasSubstr("page.html:2: root element is <html>"));
  doc = ParseElan("", "empty.eaf");
  ASSERT_FALSE(doc.ok());
  EXPECT_THAT(doc.status().message(), HasSubstr("empty.eaf:1: malformed XML"));
}

TEST(ElanTest, MissingFileNamesPath) {
  StatusOr<ElanDocument> doc = ReadElanFile("/nonexistent/x.eaf");
  ASSERT_FALSE(doc.ok());
  EXPECT_EQ(doc.status().code(), StatusCode::kIoError);
  EXPECT_THAT(doc.status().message(), HasSubstr("/nonexistent/x.eaf"));
  EXPECT_THAT(doc.status().message(), HasSubstr("No such file"));
}

TEST(ElanTest, EveryTruncatedPrefixIsAnErrorOrOk) {
  for (const char* name : {"small_valid.eaf", "unaligned_ref_cv.eaf"}) {
    const std::string text = Read(kDataDir + name);
    int errors = 0;
    for (size_t n = 0; n < text.size(); ++n) {
      StatusOr<ElanDocument> doc = ParseElan(std::string_view(text.data(), n), name);
      if (!doc.ok()) {
        ++errors;
        EXPECT_THAT(doc.status().message(), HasSubstr(name));
      }
    }
    // Only prefixes that drop nothing but the final newline can be complete documents.
    EXPECT_GE(errors, static_cast<int>(text.size()) - 2) << name;
    EXPECT_TRUE(ParseElan(text, name).ok());
  }
}

}  // namespace
}  // namespace sed
