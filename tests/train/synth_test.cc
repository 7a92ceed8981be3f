#include "sedmon/synth.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <pugixml.hpp>
#include <sstream>
#include <string>
#include <vector>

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
  fs::path p =
      fs::temp_directory_path() / ("sed_synth_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

bool IsSed(const std::string& v) { return v == "SED" || v == "EBD"; }

// Per-block labels of one annotator as the protocol defines them: -1 unusable, 0 engaged, 1 SED.
// Block k covers [0.5 k, 0.5 k + 0.5); its label is taken at its centre.
std::vector<int> BlockLabels(const std::vector<SynthSegment>& interaction,
                             std::vector<SynthSegment> engagement, double duration, bool merge) {
  if (merge) {
    std::vector<SynthSegment> merged;
    for (const auto& s : engagement) {
      if (!merged.empty() && IsSed(s.value) && IsSed(merged.back().value) &&
          s.start - merged.back().end < 1.0) {
        merged.back().end = s.end;
        merged.back().value = s.value;
      } else {
        merged.push_back(s);
      }
    }
    engagement = merged;
  }
  double first_bd = 1e30;
  for (const auto& s : engagement)
    if (s.value == "BD") first_bd = std::min(first_bd, s.start);
  const int n = static_cast<int>(duration / 0.5);
  std::vector<int> out(n, -1);
  for (int k = 0; k < n; ++k) {
    const double c = 0.5 * k + 0.25;
    bool inside = false;
    for (const auto& s : interaction) inside |= c >= s.start && c < s.end;
    if (!inside || c >= first_bd) continue;
    int label = 0;
    for (const auto& s : engagement)
      if (c >= s.start && c < s.end) label = s.value == "TBD" ? -1 : IsSed(s.value) ? 1 : 0;
    out[k] = label;
  }
  return out;
}

struct Agreement {
  double n = 0, n11 = 0, n10 = 0, n01 = 0, n00 = 0;
  void Add(const std::vector<int>& a, const std::vector<int>& b) {
    for (size_t k = 0; k < a.size(); ++k) {
      if (a[k] < 0 || b[k] < 0) continue;
      ++n;
      (a[k] ? (b[k] ? n11 : n10) : (b[k] ? n01 : n00)) += 1;
    }
  }
  double Kappa() const {
    const double po = (n11 + n00) / n;
    const double pa = (n11 + n10) / n, pb = (n11 + n01) / n;
    const double pe = pa * pb + (1 - pa) * (1 - pb);
    return (po - pe) / (1 - pe);
  }
};

TEST(SynthTest, SameSeedSameBytesOtherSeedDiffers) {
  SynthOptions o;
  o.interactions = 3;
  o.duration_scale = 0.04;
  o.threads = 2;
  const fs::path a = TempDir("a"), b = TempDir("b"), c = TempDir("c");
  ASSERT_TRUE(WriteSynthCorpus(o, a.string(), nullptr).ok());
  o.threads = 1;
  ASSERT_TRUE(WriteSynthCorpus(o, b.string(), nullptr).ok());
  o.seed = 2;
  ASSERT_TRUE(WriteSynthCorpus(o, c.string(), nullptr).ok());
  int files = 0;
  for (const char* id : {"u0001", "u0002", "u0003"})
    for (const char* f : {"openface.csv", "opensmile.csv", "robot.csv", "annotator1.eaf",
                          "annotator2.eaf", "dialog.csv"}) {
      const std::string x = ReadAll(a / id / f), y = ReadAll(b / id / f), z = ReadAll(c / id / f);
      ASSERT_FALSE(x.empty()) << id << "/" << f;
      EXPECT_EQ(x, y) << id << "/" << f;
      EXPECT_NE(x, z) << id << "/" << f;
      ++files;
    }
  EXPECT_EQ(files, 18);
  // No temporary left behind (infer/base/include/sedmon/atomic_file.h names them
  // "<file>.tmp.<pid>").
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(c);
}

// --cue-strength weakens what the sensors see and nothing else: the annotators' files are the
// same bytes, every sensor stream differs.
TEST(SynthTest, CueStrengthChangesTheStreamsNotTheAnnotations) {
  SynthOptions o;
  o.interactions = 2;
  o.duration_scale = 0.04;
  o.threads = 1;
  const fs::path a = TempDir("cue1"), b = TempDir("cue02");
  ASSERT_TRUE(WriteSynthCorpus(o, a.string(), nullptr).ok());
  o.cue_strength = 0.2;
  ASSERT_TRUE(WriteSynthCorpus(o, b.string(), nullptr).ok());
  for (const char* id : {"u0001", "u0002"}) {
    for (const char* f : {"annotator1.eaf", "annotator2.eaf"})
      EXPECT_EQ(ReadAll(a / id / f), ReadAll(b / id / f)) << id << "/" << f;
    // A stream that no cue of this short interaction touched may stay the same; not all three.
    int differ = 0;
    for (const char* f : {"openface.csv", "opensmile.csv", "robot.csv"})
      differ += ReadAll(a / id / f) != ReadAll(b / id / f) ? 1 : 0;
    EXPECT_GE(differ, 2) << id;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

int CountLines(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

TEST(SynthTest, FilesHaveHeadersAndNativeRates) {
  SynthOptions o;
  o.interactions = 10;
  o.duration_scale = 0.05;
  const fs::path dir = TempDir("rates");
  fs::create_directories(dir);
  for (int i : {0, 7}) {
    const SynthInteraction x = SimulateInteraction(o, i);
    uint64_t bytes = 0;
    ASSERT_TRUE(WriteInteraction(x, dir.string(), &bytes).ok());
    const std::string face = ReadAll(dir / "openface.csv"), smile = ReadAll(dir / "opensmile.csv"),
                      robot = ReadAll(dir / "robot.csv");
    EXPECT_EQ(bytes,
              face.size() + smile.size() + robot.size() + ReadAll(dir / "annotator1.eaf").size() +
                  ReadAll(dir / "annotator2.eaf").size() + ReadAll(dir / "dialog.csv").size());
    EXPECT_EQ(
        face.rfind("frame, face_id, timestamp, confidence, success, gaze_angle_x, gaze_angle_y, ",
                   0),
        0u);
    EXPECT_NE(face.find("AU45_r, AU01_c"), std::string::npos);
    EXPECT_EQ(
        smile.rfind(
            "name;frameTime;voiceProb_sma;F0_sma;pcm_loudness_sma;pcm_LOGenergy_sma;mfcc_sma[1]",
            0),
        0u);
    EXPECT_NE(smile.find("\n'unknown';0.010000;"), std::string::npos);
    EXPECT_EQ(robot.rfind("timestamp,sonar_front,face_distance,head_x,head_y,head_z,engagement_"
                          "zone,looking_at_robot\n",
                          0),
              0u);
    EXPECT_GE(x.openface_fps, 15);
    EXPECT_LE(x.openface_fps, 30);
    EXPECT_EQ(CountLines(face) - 1, static_cast<int>(x.duration * x.openface_fps) + 1);
    EXPECT_EQ(CountLines(smile) - 1, static_cast<int>(x.duration * 100) + 1);
    EXPECT_EQ(CountLines(robot) - 1, static_cast<int>(x.duration * 10) + 1);
    // Every OpenFace row has the header's number of fields; some faces are lost.
    std::istringstream in(face);
    std::string line;
    std::getline(in, line);
    const auto fields = std::count(line.begin(), line.end(), ',');
    EXPECT_EQ(fields + 1, 5 + 2 + 6 + 17 + 18);
    int lost = 0;
    while (std::getline(in, line)) {
      ASSERT_EQ(std::count(line.begin(), line.end(), ','), fields) << line;
      lost += line.find(", 0, 0, 0,") != std::string::npos;
    }
    EXPECT_GT(lost, 0);
    // Robot topics are sometimes empty.
    EXPECT_NE(robot.find(",,"), std::string::npos);

    // The ELAN files: EAF 3.0, the three tiers, a controlled vocabulary, TurnTalk identical.
    std::string turn_talk[2];
    for (int a = 0; a < 2; ++a) {
      pugi::xml_document doc;
      const fs::path p = dir / ("annotator" + std::to_string(a + 1) + ".eaf");
      ASSERT_TRUE(doc.load_file(p.c_str())) << p;
      auto root = doc.child("ANNOTATION_DOCUMENT");
      EXPECT_STREQ(root.attribute("FORMAT").value(), "3.0");
      EXPECT_STREQ(root.child("HEADER").attribute("TIME_UNITS").value(), "milliseconds");
      EXPECT_TRUE(root.find_child_by_attribute("CONTROLLED_VOCABULARY", "CV_ID", "EngagementCV"));
      std::map<std::string, long> slots;
      long prev = -1;
      for (auto ts : root.child("TIME_ORDER").children("TIME_SLOT")) {
        const long v = ts.attribute("TIME_VALUE").as_llong();
        EXPECT_GE(v, prev);
        prev = v;
        slots[ts.attribute("TIME_SLOT_ID").value()] = v;
      }
      int tiers = 0;
      for (auto tier : root.children("TIER")) {
        ++tiers;
        const std::string id = tier.attribute("TIER_ID").value();
        long last_end = -1;
        for (auto ann : tier.children("ANNOTATION")) {
          auto al = ann.child("ALIGNABLE_ANNOTATION");
          const long b = slots.at(al.attribute("TIME_SLOT_REF1").value());
          const long e = slots.at(al.attribute("TIME_SLOT_REF2").value());
          EXPECT_LT(b, e) << id;
          EXPECT_LE(last_end, b) << id << " overlaps";
          last_end = e;
          if (id == "TurnTalk")
            turn_talk[a] +=
                std::to_string(b) + al.child_value("ANNOTATION_VALUE") + std::to_string(e) + ";";
        }
      }
      EXPECT_EQ(tiers, 3);
    }
    EXPECT_FALSE(turn_talk[0].empty());
    EXPECT_EQ(turn_talk[0], turn_talk[1]);
  }
  fs::remove_all(dir);
}

struct CorpusStats {
  int n = 0, single = 0, multi = 0, multi_mono = 0, stayed = 0;
  std::array<int, 6> left{};
  double dur_sum = 0, dur_sq = 0;
  int sed = 0;
  double sed_sum = 0, sed_sq = 0, last_sum = 0, last_sq = 0;
  int last_n = 0, tbd = 0;
  int annotated = 0;  // SED / EBD segments of both annotators
  double annotated_sum = 0;
  double usable = 0, sed_time = 0;
  Agreement raw, merged;
};

CorpusStats Stats(const SynthOptions& o, int n) {
  CorpusStats st;
  for (int i = 0; i < n; ++i) {
    const SynthInteraction x = SimulateInteraction(o, i);
    ++st.n;
    st.single += !x.multi_party;
    st.multi += x.multi_party;
    st.multi_mono += x.ends_single;
    ++st.left[x.leave_phase];
    const double d = (x.interaction_end - x.interaction_start) / 60;
    st.dur_sum += d;
    st.dur_sq += d * d;
    std::vector<double> seds;
    for (const auto& s : x.truth_engagement) {
      if (IsSed(s.value)) seds.push_back(s.end - s.start);
      st.tbd += s.value == "TBD";
    }
    for (size_t k = 0; k < seds.size(); ++k) {
      ++st.sed;
      st.sed_sum += seds[k];
      st.sed_sq += seds[k] * seds[k];
      if (k + 1 == seds.size()) {
        ++st.last_n;
        st.last_sum += seds[k];
        st.last_sq += seds[k] * seds[k];
      }
    }
    for (const auto& e : x.annotators_engagement)
      for (const auto& s : e)
        if (IsSed(s.value)) ++st.annotated, st.annotated_sum += s.end - s.start;
    std::array<SynthSegment, 1> inter{SynthSegment{x.interaction_start, x.interaction_end, "Mono"}};
    const auto truth =
        BlockLabels({inter.begin(), inter.end()}, x.truth_engagement, x.duration, false);
    for (int l : truth) {
      st.usable += l >= 0;
      st.sed_time += l == 1;
    }
    for (bool merge : {false, true}) {
      const auto a =
          BlockLabels(x.annotators_interaction[0], x.annotators_engagement[0], x.duration, merge);
      const auto b =
          BlockLabels(x.annotators_interaction[1], x.annotators_engagement[1], x.duration, merge);
      (merge ? st.merged : st.raw).Add(a, b);
    }
  }
  return st;
}

double Sd(double sum, double sq, int n) {
  return std::sqrt(std::max(0.0, sq / n - (sum / n) * (sum / n)));
}

TEST(SynthTest, CorpusStatisticsLookLikeUeHri) {
  SynthOptions o;  // 278 interactions: the plan; only the first 100 are simulated
  const CorpusStats st = Stats(o, 100);
  std::printf(
      "100 interactions: %d single, %d multi (%d end single); left %d/%d/%d/%d/%d, stayed %d\n"
      "duration %.2f +- %.2f min; SED %.2f per interaction, %.2f +- %.2f s; last %.2f +- %.2f s; "
      "TBD %d; SED fraction %.3f; kappa %.3f, merged %.3f; annotated %.2f per interaction per "
      "annotator, %.2f s\n",
      st.single, st.multi, st.multi_mono, st.left[0], st.left[1], st.left[2], st.left[3],
      st.left[4], st.left[5], st.dur_sum / st.n, Sd(st.dur_sum, st.dur_sq, st.n),
      static_cast<double>(st.sed) / st.n, st.sed_sum / st.sed, Sd(st.sed_sum, st.sed_sq, st.sed),
      st.last_sum / st.last_n, Sd(st.last_sum, st.last_sq, st.last_n), st.tbd,
      st.sed_time / st.usable, st.raw.Kappa(), st.merged.Kappa(), st.annotated / (2.0 * st.n),
      st.annotated_sum / st.annotated);
  EXPECT_GT(st.multi, 15);
  EXPECT_LT(st.multi, 40);
  EXPECT_GT(st.left[5], 5);
  EXPECT_NEAR(st.dur_sum / st.n, 7.0, 1.5);
  EXPECT_NEAR(Sd(st.dur_sum, st.dur_sq, st.n), 5.0, 2.5);
  EXPECT_NEAR(static_cast<double>(st.sed) / st.n, 6.0, 2.0);
  EXPECT_NEAR(st.sed_sum / st.sed, 6.0, 2.0);
  EXPECT_GT(st.last_sum / st.last_n, st.sed_sum / st.sed);
  EXPECT_GT(st.tbd, 0);
  EXPECT_GT(st.sed_time / st.usable, 0.05);
  EXPECT_LT(st.sed_time / st.usable, 0.15);
  EXPECT_GT(st.raw.Kappa(), 0.65);
  EXPECT_LT(st.raw.Kappa(), 0.80);
  EXPECT_GT(st.merged.Kappa(), st.raw.Kappa());
  // The annotators count about the paper's ~6 segments of 6 s (issue 12): their omissions (missed
  // and lumped SEDs) balance their additions (false alarms, splits), so they stay near the truth.
  const double annotated = st.annotated / (2.0 * st.n);
  EXPECT_GE(annotated, 5.0);
  EXPECT_LE(annotated, 7.0);
  EXPECT_NEAR(annotated, static_cast<double>(st.sed) / st.n, 0.6);
  EXPECT_NEAR(st.annotated_sum / st.annotated, 6.0, 1.8);
}

TEST(SynthTest, FullCorpusPlanHasUeHriCounts) {
  SynthOptions o;
  int single = 0, multi_mono = 0, stayed = 0, welcome = 0;
  for (int i = 0; i < o.interactions; ++i) {
    SynthOptions quick = o;
    quick.duration_scale = 0.01;
    const SynthInteraction x = SimulateInteraction(quick, i);
    single += !x.multi_party;
    multi_mono += x.ends_single;
    stayed += x.leave_phase == 5;
    welcome += x.leave_phase == 1;
    EXPECT_EQ(x.annotators_interaction[0].size(), x.ends_single ? 2u : 1u);
  }
  EXPECT_EQ(single, 209);
  EXPECT_EQ(multi_mono, 32);
  EXPECT_EQ(stayed, 46);
  EXPECT_EQ(welcome, 72);
}

TEST(SynthTest, EarlyLeaversEndWithEbdThenBd) {
  SynthOptions o;
  o.interactions = 60;
  o.duration_scale = 0.3;
  int leavers = 0;
  for (int i = 0; i < o.interactions; ++i) {
    const SynthInteraction x = SimulateInteraction(o, i);
    for (int a = -1; a < 2; ++a) {
      const auto& e = a < 0 ? x.truth_engagement : x.annotators_engagement[a];
      if (x.leave_phase == 5) {
        for (const auto& s : e) EXPECT_NE(s.value, "BD");
        continue;
      }
      ASSERT_GE(e.size(), 1u);
      EXPECT_EQ(e.back().value, "BD") << x.id;
      EXPECT_NEAR(e.back().end, x.interaction_end, 1.5);
      int ebd = 0;
      for (const auto& s : e) ebd += s.value == "EBD";
      EXPECT_LE(ebd, 1);
      if (a < 0) {
        ASSERT_GE(e.size(), 2u);
        EXPECT_EQ(e[e.size() - 2].value, "EBD") << x.id;
      }
    }
    leavers += x.leave_phase < 5;
  }
  EXPECT_GT(leavers, 30);
}

// Block means and variances of the 45 sensor features (model order of
// infer/features/include/sedmon/features.h minus the three dialog ones), for the cue checks.
class BlockSink : public SynthStreamSink {
 public:
  static constexpr int kRaw = 45;
  enum {
    kSonar = 0,
    kLooking = 6,
    kGazeYaw = 7,
    kHeadYaw = 9,
    kAu04 = 14,
    kAu12 = 20,
    kLoudness = 31
  };
  explicit BlockSink(double duration) : n_(static_cast<int>(duration / 0.5) + 1) {
    sum_.assign(n_ * kRaw, 0);
    sq_.assign(n_ * kRaw, 0);
    cnt_.assign(n_ * kRaw, 0);
  }
  void OnOpenFace(const SynthOpenFaceRow& r) override {
    if (!r.success) return;
    Add(7, r.t, r.gaze_x);
    Add(8, r.t, r.gaze_y);
    Add(9, r.t, r.pose_r[1]);
    Add(10, r.t, r.pose_r[0]);
    Add(11, r.t, r.pose_r[2]);
    for (int k = 0; k < 17; ++k) Add(12 + k, r.t, r.au_r[k] / 5);
  }
  void OnOpenSmile(const SynthOpenSmileRow& r) override {
    Add(29, r.t, r.voice_prob);
    Add(30, r.t, r.f0);
    Add(31, r.t, r.loudness);
    Add(32, r.t, r.log_energy);
    for (int k = 0; k < 12; ++k) Add(33 + k, r.t, r.mfcc[k]);
  }
  void OnRobot(const SynthRobotRow& r) override {
    const float v[7] = {r.sonar,
                        r.face_distance,
                        r.head[0],
                        r.head[1],
                        r.head[2],
                        static_cast<float>(r.zone),
                        static_cast<float>(r.looking)};
    for (int k = 0; k < 7; ++k)
      if (!(r.missing & (1u << k))) Add(k, r.t, v[k]);
  }
  int blocks() const { return n_; }
  // Mean (var = false) or population variance of raw feature f in block k; NaN when missing.
  double Get(int f, int k, bool var = false) const {
    const size_t i = static_cast<size_t>(k) * kRaw + f;
    if (k < 0 || k >= n_ || cnt_[i] == 0) return NAN;
    const double m = sum_[i] / cnt_[i];
    return var ? std::max(0.0, sq_[i] / cnt_[i] - m * m) : m;
  }

 private:
  void Add(int f, double t, double v) {
    const int k = static_cast<int>(t / 0.5);
    if (k < 0 || k >= n_) return;
    const size_t i = static_cast<size_t>(k) * kRaw + f;
    sum_[i] += v;
    sq_[i] += v * v;
    ++cnt_[i];
  }
  int n_;
  std::vector<double> sum_, sq_, cnt_;
};

double Auc(std::vector<std::pair<double, int>> v) {
  std::sort(v.begin(), v.end());
  double rank_sum = 0, pos = 0;
  for (size_t i = 0; i < v.size();) {
    size_t j = i;
    while (j < v.size() && v[j].first == v[i].first) ++j;
    const double r = 0.5 * (i + 1 + j);
    for (size_t k = i; k < j; ++k)
      if (v[k].second) rank_sum += r, ++pos;
    i = j;
  }
  const double neg = v.size() - pos;
  return (rank_sum - pos * (pos + 1) / 2) / (pos * neg);
}

struct BlockData {
  std::vector<std::vector<double>> x;  // per usable block: 90 features (NaN = missing)
  std::vector<int> y, interaction;
  std::vector<int> index;  // block index within its interaction
};

// Blocks of `n` interactions, labelled by the latent truth at the block `eta_blocks` earlier.
BlockData Blocks(const SynthOptions& o, int n) {
  BlockData d;
  for (int i = 0; i < n; ++i) {
    const SynthInteraction x = SimulateInteraction(o, i);
    BlockSink sink(x.duration);
    GenerateSynthStreams(x, &sink);
    std::array<SynthSegment, 1> inter{SynthSegment{x.interaction_start, x.interaction_end, "Mono"}};
    const auto labels =
        BlockLabels({inter.begin(), inter.end()}, x.truth_engagement, x.duration, false);
    for (size_t k = 0; k < labels.size(); ++k) {
      if (labels[k] < 0) continue;
      std::vector<double> f;
      for (int r = 0; r < BlockSink::kRaw; ++r) f.push_back(sink.Get(r, static_cast<int>(k)));
      for (int r = 0; r < BlockSink::kRaw; ++r) f.push_back(sink.Get(r, static_cast<int>(k), true));
      d.x.push_back(f);
      d.y.push_back(labels[k]);
      d.interaction.push_back(i);
      d.index.push_back(static_cast<int>(k));
    }
  }
  return d;
}

// AUC on the test interactions (odd) of an L2 logistic regression trained on the even ones, on
// the features of block t and of the `history` blocks before it, labelled at block t - eta.
double LinearAuc(const BlockData& d, int history, int eta) {
  const int nf = static_cast<int>(d.x[0].size());
  // Rows: for each block with `history` predecessors in the same interaction (contiguous) and
  // a label eta blocks earlier.
  std::vector<std::vector<double>> x;
  std::vector<int> y, test;
  for (size_t r = 0; r < d.x.size(); ++r) {
    const int back = std::max(history, eta);
    if (r < static_cast<size_t>(back)) continue;
    const size_t first = r - back;
    if (d.interaction[first] != d.interaction[r] || d.index[r] - d.index[first] != back) continue;
    // Block t, and the mean of the `history` blocks before it.
    std::vector<double> f = d.x[r];
    if (history > 0) {
      std::vector<double> past(nf, 0), n(nf, 0);
      for (int h = 1; h <= history; ++h)
        for (int j = 0; j < nf; ++j)
          if (!std::isnan(d.x[r - h][j])) past[j] += d.x[r - h][j], ++n[j];
      for (int j = 0; j < nf; ++j) f.push_back(n[j] ? past[j] / n[j] : NAN);
    }
    x.push_back(f);
    y.push_back(d.y[r - eta]);
    test.push_back(d.interaction[r] % 2);
  }
  const int m = static_cast<int>(x[0].size());
  std::vector<double> mean(m, 0), sd(m, 0), cnt(m, 0);
  for (size_t r = 0; r < x.size(); ++r)
    for (int j = 0; j < m; ++j)
      if (!test[r] && !std::isnan(x[r][j])) mean[j] += x[r][j], ++cnt[j];
  for (int j = 0; j < m; ++j) mean[j] = cnt[j] ? mean[j] / cnt[j] : 0;
  for (auto& row : x)
    for (int j = 0; j < m; ++j)
      if (std::isnan(row[j])) row[j] = mean[j];
  for (size_t r = 0; r < x.size(); ++r)
    for (int j = 0; j < m; ++j)
      if (!test[r]) sd[j] += (x[r][j] - mean[j]) * (x[r][j] - mean[j]);
  double n_train = 0, n_pos = 0;
  for (size_t r = 0; r < x.size(); ++r) n_train += !test[r], n_pos += !test[r] && y[r];
  for (int j = 0; j < m; ++j) sd[j] = std::sqrt(sd[j] / n_train) + 1e-9;
  for (auto& row : x)
    for (int j = 0; j < m; ++j) row[j] = (row[j] - mean[j]) / sd[j];
  // Class-weighted batch gradient descent.
  std::vector<double> w(m + 1, 0);
  const double wpos = n_train / (2 * n_pos), wneg = n_train / (2 * (n_train - n_pos));
  for (int it = 0; it < 400; ++it) {
    std::vector<double> g(m + 1, 0);
    for (size_t r = 0; r < x.size(); ++r) {
      if (test[r]) continue;
      double z = w[m];
      for (int j = 0; j < m; ++j) z += w[j] * x[r][j];
      const double p = 1 / (1 + std::exp(-z));
      const double e = (p - y[r]) * (y[r] ? wpos : wneg);
      for (int j = 0; j < m; ++j) g[j] += e * x[r][j];
      g[m] += e;
    }
    for (int j = 0; j <= m; ++j) w[j] -= 0.2 * (g[j] / n_train + (j < m ? 1e-3 * w[j] : 0));
  }
  std::vector<std::pair<double, int>> scores;
  for (size_t r = 0; r < x.size(); ++r) {
    if (!test[r]) continue;
    double z = w[m];
    for (int j = 0; j < m; ++j) z += w[j] * x[r][j];
    scores.push_back({z, y[r]});
  }
  return Auc(scores);
}

TEST(SynthTest, CuesDifferButNoFeatureGivesTheLabelAway) {
  SynthOptions o;
  o.interactions = 40;
  o.duration_scale = 0.3;
  const BlockData d = Blocks(o, o.interactions);
  const auto names = [] {
    std::vector<std::string> v;
    for (int f = 0; f < BlockSink::kRaw; ++f) v.push_back("raw" + std::to_string(f));
    return v;
  }();
  double best = 0;
  int best_f = -1;
  std::vector<double> auc(2 * BlockSink::kRaw);
  for (int f = 0; f < 2 * BlockSink::kRaw; ++f) {
    std::vector<std::pair<double, int>> v;
    for (size_t r = 0; r < d.x.size(); ++r)
      if (!std::isnan(d.x[r][f])) v.push_back({d.x[r][f], d.y[r]});
    auc[f] = Auc(v);
    const double sep = std::max(auc[f], 1 - auc[f]);
    EXPECT_LT(sep, 0.9) << "feature " << f % BlockSink::kRaw
                        << (f < BlockSink::kRaw ? " mean" : " var");
    if (sep > best) best = sep, best_f = f;
  }
  std::printf(
      "%zu blocks; best single feature %d AUC %.3f; sonar %.3f looking %.3f gaze_yaw var %.3f "
      "head_yaw var %.3f AU12 %.3f AU04 %.3f\n",
      d.x.size(), best_f, best, auc[BlockSink::kSonar], auc[BlockSink::kLooking],
      auc[BlockSink::kRaw + BlockSink::kGazeYaw], auc[BlockSink::kRaw + BlockSink::kHeadYaw],
      auc[BlockSink::kAu12], auc[BlockSink::kAu04]);
  EXPECT_GT(auc[BlockSink::kSonar], 0.55);                      // farther away
  EXPECT_LT(auc[BlockSink::kLooking], 0.45);                    // looks at the robot less
  EXPECT_GT(auc[BlockSink::kRaw + BlockSink::kHeadYaw], 0.55);  // moves the head more
  EXPECT_LT(auc[BlockSink::kAu12], 0.5);                        // smiles less
  EXPECT_GT(auc[BlockSink::kAu04], 0.5);                        // frowns more
  EXPECT_GT(best, 0.6);

  // A linear model on one block is informative but far from perfect; a buffer (labelling the
  // window by an earlier block, whose evidence keeps arriving after it) adds to it.
  const double one = LinearAuc(d, /*history=*/0, /*eta=*/0);
  const double window = LinearAuc(d, /*history=*/4, /*eta=*/0);
  const double buffered = LinearAuc(d, /*history=*/4, /*eta=*/2);
  std::printf("linear AUC: one block %.3f, window 2 s %.3f, window 2 s + buffer 1 s %.3f\n", one,
              window, buffered);
  EXPECT_GT(one, 0.65);
  EXPECT_LT(one, 0.9);
  EXPECT_GT(window, one - 0.02);
  EXPECT_GT(buffered, one + 0.02);
}

}  // namespace
}  // namespace sed
