// Writing the synthetic corpus: the three CSV streams (fixed-point formatting without iostreams),
// the two ELAN files, temp-name-then-rename, and the parallel corpus writer.
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>

#include "sedmon/atomic_file.h"
#include "sedmon/corpus_provenance.h"
#include "sedmon/dialog_csv.h"
#include "sedmon/synth.h"

namespace sed {
namespace {

constexpr size_t kFlushBytes = 1 << 20;
constexpr int64_t kPow10[] = {1, 10, 100, 1000, 10000, 100000, 1000000};

// Appends v with `decimals` digits after the point (0 <= decimals <= 6), like printf("%.*f").
inline void AppendFixed(std::string* out, double v, int decimals) {
  char buf[32];
  char* p = buf;
  if (!std::isfinite(v)) v = 0;
  int64_t r = std::llround(v * kPow10[decimals]);
  if (r < 0) {
    *p++ = '-';
    r = -r;
  }
  const int64_t whole = r / kPow10[decimals];
  p = std::to_chars(p, buf + sizeof buf, whole).ptr;
  if (decimals > 0) {
    *p++ = '.';
    int64_t frac = r % kPow10[decimals];
    for (int d = decimals - 1; d >= 0; --d) {
      p[d] = static_cast<char>('0' + frac % 10);
      frac /= 10;
    }
    p += decimals;
  }
  out->append(buf, p);
}

inline void AppendInt(std::string* out, int64_t v) {
  char buf[24];
  out->append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}

// A file written through a buffer to a temporary beside `path`, committed by Close() with the one
// atomic writer (infer/base/include/sedmon/atomic_file.h: fsync, rename, fsync of the folder).
class TempFile {
 public:
  explicit TempFile(std::string path) : path_(std::move(path)), tmp_(TempPathFor(path_)) {
    file_ = std::fopen(tmp_.c_str(), "wb");
    if (!file_)
      status_ = Status::IoError(tmp_ + ": cannot open for writing: " + std::strerror(errno));
    buf_.reserve(kFlushBytes + 4096);
  }
  ~TempFile() {
    if (file_) {
      std::fclose(file_);
      std::remove(tmp_.c_str());
    }
  }
  std::string* buf() { return &buf_; }
  void MaybeFlush() {
    if (buf_.size() >= kFlushBytes) Flush();
  }
  Status Close(uint64_t* bytes) {
    Flush();
    if (!file_) return status_;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    if (!closed && status_.ok()) status_ = Status::IoError(tmp_ + ": close failed");
    if (status_.ok()) status_ = CommitFile(tmp_, path_);  // removes tmp_ on error
    if (!status_.ok()) std::remove(tmp_.c_str());
    if (bytes) *bytes += written_;
    return status_;
  }

 private:
  void Flush() {
    if (file_ && status_.ok() && !buf_.empty() &&
        std::fwrite(buf_.data(), 1, buf_.size(), file_) != buf_.size())
      status_ =
          Status::IoError(tmp_ + ": write failed after " + std::to_string(written_) + " bytes");
    written_ += buf_.size();
    buf_.clear();
  }

  std::string path_, tmp_;
  FILE* file_ = nullptr;
  std::string buf_;
  uint64_t written_ = 0;
  Status status_;
};

class CsvSink : public SynthStreamSink {
 public:
  explicit CsvSink(const std::string& dir)
      : face_(dir + "/openface.csv"), smile_(dir + "/opensmile.csv"), robot_(dir + "/robot.csv") {
    std::string* b = face_.buf();
    b->append(
        "frame, face_id, timestamp, confidence, success, gaze_angle_x, gaze_angle_y, pose_Tx, "
        "pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz");
    for (const char* au : kSynthAuNames) b->append(", ").append(au).append("_r");
    for (const char* au : {"AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12",
                           "AU14", "AU15", "AU17", "AU20", "AU23", "AU25", "AU26", "AU28", "AU45"})
      b->append(", ").append(au).append("_c");
    b->push_back('\n');
    b = smile_.buf();
    b->append("name;frameTime;voiceProb_sma;F0_sma;pcm_loudness_sma;pcm_LOGenergy_sma");
    for (int k = 1; k <= 12; ++k) b->append(";mfcc_sma[").append(std::to_string(k)).append("]");
    b->push_back('\n');
    robot_.buf()->append(
        "timestamp,sonar_front,face_distance,head_x,head_y,head_z,engagement_zone,looking_at_"
        "robot\n");
  }

  void OnOpenFace(const SynthOpenFaceRow& r) override {
    std::string* b = face_.buf();
    AppendInt(b, r.frame);
    b->append(", 0, ");
    AppendFixed(b, r.t, 3);
    b->append(", ");
    AppendFixed(b, r.confidence, 2);
    if (!r.success) {
      // OpenFace writes zeros when it has no face.
      b->append(", 0, 0, 0, 0, 0, 0, 0, 0, 0");
      for (int k = 0; k < 17 + 18; ++k) b->append(", 0");
    } else {
      b->append(", 1, ");
      AppendFixed(b, r.gaze_x, 3);
      b->append(", ");
      AppendFixed(b, r.gaze_y, 3);
      for (float v : r.pose_t) {
        b->append(", ");
        AppendFixed(b, v, 1);
      }
      for (float v : r.pose_r) {
        b->append(", ");
        AppendFixed(b, v, 3);
      }
      for (float v : r.au_r) {
        b->append(", ");
        AppendFixed(b, v, 2);
      }
      for (uint8_t c : r.au_c) b->append(c ? ", 1" : ", 0");
    }
    b->push_back('\n');
    face_.MaybeFlush();
  }

  void OnOpenSmile(const SynthOpenSmileRow& r) override {
    std::string* b = smile_.buf();
    b->append("'unknown';");
    AppendFixed(b, r.t, 6);
    b->push_back(';');
    AppendFixed(b, r.voice_prob, 4);
    b->push_back(';');
    AppendFixed(b, r.f0, 2);
    b->push_back(';');
    AppendFixed(b, r.loudness, 4);
    b->push_back(';');
    AppendFixed(b, r.log_energy, 3);
    for (float v : r.mfcc) {
      b->push_back(';');
      AppendFixed(b, v, 3);
    }
    b->push_back('\n');
    smile_.MaybeFlush();
  }

  void OnRobot(const SynthRobotRow& r) override {
    std::string* b = robot_.buf();
    AppendFixed(b, r.t, 3);
    const float vals[5] = {r.sonar, r.face_distance, r.head[0], r.head[1], r.head[2]};
    for (int k = 0; k < 5; ++k) {
      b->push_back(',');
      if (!(r.missing & (1u << k))) AppendFixed(b, vals[k], 3);
    }
    b->push_back(',');
    if (!(r.missing & (1u << 5))) AppendInt(b, r.zone);
    b->push_back(',');
    if (!(r.missing & (1u << 6))) AppendInt(b, r.looking);
    b->push_back('\n');
    robot_.MaybeFlush();
  }

  Status Close(uint64_t* bytes) {
    Status s1 = face_.Close(bytes), s2 = smile_.Close(bytes), s3 = robot_.Close(bytes);
    return !s1.ok() ? s1 : !s2.ok() ? s2 : s3;
  }

 private:
  TempFile face_, smile_, robot_;
};

int64_t Ms(double seconds) { return std::llround(std::max(0.0, seconds) * 1000.0); }

struct CvDef {
  const char* id;
  const char* description;
  std::vector<std::pair<const char*, const char*>> entries;  // value, description
};

const std::vector<CvDef>& Vocabularies() {
  static const std::vector<CvDef> kCvs = {
      {"InteractionCV", "number of users", {{"Mono", "one user"}, {"Multi", "several users"}}},
      {"EngagementCV",
       "engagement decrease",
       {{"SED", "sign of engagement decrease"},
        {"EBD", "early sign of breakdown: the last SED before the user leaves"},
        {"TBD", "temporary breakdown"},
        {"BD", "breakdown: the user leaves before the end"}}},
      {"TurnTalkCV", "who speaks", {{"Robot", "the robot speaks"}, {"User", "the user speaks"}}},
  };
  return kCvs;
}

}  // namespace

std::string SynthEafText(const SynthInteraction& x, int annotator) {
  struct Tier {
    const char* id;
    const char* type;
    const std::vector<SynthSegment>* segs;
  };
  const Tier tiers[3] = {{"Interaction", "interaction", &x.annotators_interaction[annotator]},
                         {"Engagement", "engagement", &x.annotators_engagement[annotator]},
                         {"TurnTalk", "turntalk", &x.turns}};
  // Time slots in time order (ties: by creation), two per annotation.
  std::vector<std::pair<int64_t, int>> slots;  // (ms, creation order)
  for (const auto& tier : tiers)
    for (const auto& s : *tier.segs) {
      const int64_t b = Ms(s.start);
      const int64_t e = std::max(b + 1, Ms(s.end));
      slots.push_back({b, static_cast<int>(slots.size())});
      slots.push_back({e, static_cast<int>(slots.size())});
    }
  std::vector<int> order(slots.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return slots[a].first < slots[b].first; });
  std::vector<int> slot_id(slots.size());
  for (size_t i = 0; i < order.size(); ++i) slot_id[order[i]] = static_cast<int>(i) + 1;

  std::string o;
  o.reserve(200 * slots.size() + 4096);
  o += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  o += "<ANNOTATION_DOCUMENT AUTHOR=\"sedmon corpus synth (annotator ";
  o += std::to_string(annotator + 1);
  o += ")\" DATE=\"2000-01-01T00:00:00+00:00\" FORMAT=\"3.0\" VERSION=\"3.0\" "
       "xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
       "xsi:noNamespaceSchemaLocation=\"http://www.mpi.nl/tools/elan/EAFv3.0.xsd\">\n";
  o += "    <HEADER MEDIA_FILE=\"\" TIME_UNITS=\"milliseconds\">\n";
  o += "        <MEDIA_DESCRIPTOR MEDIA_URL=\"file:///synthetic/" + x.id +
       ".mp4\" MIME_TYPE=\"video/mp4\" RELATIVE_MEDIA_URL=\"./" + x.id + ".mp4\"/>\n";
  o += "        <PROPERTY NAME=\"lastUsedAnnotationId\">" + std::to_string(slots.size() / 2) +
       "</PROPERTY>\n";
  o += "    </HEADER>\n    <TIME_ORDER>\n";
  for (size_t i = 0; i < order.size(); ++i) {
    o += "        <TIME_SLOT TIME_SLOT_ID=\"ts";
    AppendInt(&o, static_cast<int64_t>(i) + 1);
    o += "\" TIME_VALUE=\"";
    AppendInt(&o, slots[order[i]].first);
    o += "\"/>\n";
  }
  o += "    </TIME_ORDER>\n";
  int slot = 0, ann = 0;
  for (const auto& tier : tiers) {
    o += std::string("    <TIER LINGUISTIC_TYPE_REF=\"") + tier.type + "\" TIER_ID=\"" + tier.id +
         "\"";
    if (tier.segs->empty()) {
      o += "/>\n";
      continue;
    }
    o += ">\n";
    for (const auto& s : *tier.segs) {
      o += "        <ANNOTATION>\n            <ALIGNABLE_ANNOTATION ANNOTATION_ID=\"a";
      AppendInt(&o, ++ann);
      o += "\" TIME_SLOT_REF1=\"ts";
      AppendInt(&o, slot_id[slot++]);
      o += "\" TIME_SLOT_REF2=\"ts";
      AppendInt(&o, slot_id[slot++]);
      o += "\">\n                <ANNOTATION_VALUE>" + s.value +
           "</ANNOTATION_VALUE>\n            </ALIGNABLE_ANNOTATION>\n        </ANNOTATION>\n";
    }
    o += "    </TIER>\n";
  }
  const char* types[3][2] = {
      {"interaction", "InteractionCV"}, {"engagement", "EngagementCV"}, {"turntalk", "TurnTalkCV"}};
  for (const auto& t : types)
    o += std::string("    <LINGUISTIC_TYPE CONTROLLED_VOCABULARY_REF=\"") + t[1] +
         "\" GRAPHIC_REFERENCES=\"false\" LINGUISTIC_TYPE_ID=\"" + t[0] +
         "\" TIME_ALIGNABLE=\"true\"/>\n";
  o += "    <LANGUAGE LANG_DEF=\"http://cdb.iso.org/lg/CDB-00130975-001\" LANG_ID=\"und\" "
       "LANG_LABEL=\"undetermined (und)\"/>\n";
  for (const auto& cv : Vocabularies()) {
    o += std::string("    <CONTROLLED_VOCABULARY CV_ID=\"") + cv.id + "\">\n";
    o +=
        std::string("        <DESCRIPTION LANG_REF=\"und\">") + cv.description + "</DESCRIPTION>\n";
    for (const auto& [value, desc] : cv.entries) {
      o += std::string("        <CV_ENTRY_ML CVE_ID=\"cve_") + value + "\">\n";
      o += std::string("            <CVE_VALUE DESCRIPTION=\"") + desc + "\" LANG_REF=\"und\">" +
           value + "</CVE_VALUE>\n        </CV_ENTRY_ML>\n";
    }
    o += "    </CONTROLLED_VOCABULARY>\n";
  }
  o += "</ANNOTATION_DOCUMENT>\n";
  return o;
}

Status WriteInteraction(const SynthInteraction& interaction, const std::string& dir,
                        uint64_t* bytes, DialogFeatures dialog, bool* no_turns) {
  uint64_t n = 0;
  {
    CsvSink sink(dir);
    GenerateSynthStreams(interaction, &sink);
    SED_RETURN_IF_ERROR(sink.Close(&n));
  }
  for (int a = 0; a < 2; ++a) {
    TempFile f(dir + "/annotator" + std::to_string(a + 1) + ".eaf");
    *f.buf() = SynthEafText(interaction, a);
    SED_RETURN_IF_ERROR(f.Close(&n));
  }
  // From the files just written, not from `interaction`: the rows and their span are then those
  // train_sed predict derives from this folder, by the same code.
  DialogCsvSource source;
  source.interaction_dir = dir;
  source.dialog = dialog;
  source.allow_no_turns = true;  // a short interaction may hold no turn: predict has no DIALOG
  SED_ASSIGN_OR_RETURN(DialogCsvRows rows, DeriveDialogCsv(source));
  {
    TempFile f(dir + "/dialog.csv");
    *f.buf() = DialogCsvText(rows.samples);
    SED_RETURN_IF_ERROR(f.Close(&n));
  }
  if (no_turns) *no_turns = rows.no_turns;
  if (bytes) *bytes += n;
  return Status::Ok();
}

namespace {
Status MakeDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) {
    struct stat st;
    if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) return Status::Ok();
    return Status::IoError(path + ": exists and is not a directory");
  }
  return Status::IoError(path + ": cannot create directory: " + std::strerror(errno));
}
}  // namespace

Status WriteSynthCorpus(const SynthOptions& options, const std::string& out_dir,
                        const std::function<void(int done, int total)>& progress,
                        SynthCorpusSummary* summary) {
  if (options.interactions <= 0)
    return Status::InvalidArgument("--interactions: expected a positive count, got " +
                                   std::to_string(options.interactions));
  if (!(options.duration_scale > 0))
    return Status::InvalidArgument("--duration-scale: expected a positive factor");
  const auto t0 = std::chrono::steady_clock::now();
  // mkdir -p for out_dir.
  for (size_t pos = 1; pos <= out_dir.size(); ++pos)
    if (pos == out_dir.size() || out_dir[pos] == '/')
      SED_RETURN_IF_ERROR(MakeDir(out_dir.substr(0, pos)));

  const int total = options.interactions;
  int threads =
      options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, total));
  std::atomic<int> next{0};
  std::mutex mu;
  int done = 0;
  Status first_error;
  SynthCorpusSummary sum;
  sum.interactions = total;
  auto work = [&] {
    for (int i = next++; i < total; i = next++) {
      const SynthInteraction x = SimulateInteraction(options, i);
      const std::string dir = out_dir + "/" + x.id;
      uint64_t bytes = 0;
      bool no_turns = false;
      Status s = MakeDir(dir);
      if (s.ok()) s = WriteInteraction(x, dir, &bytes, options.dialog, &no_turns);
      std::lock_guard<std::mutex> lock(mu);
      if (!s.ok()) {
        if (first_error.ok()) first_error = s;
        next = total;  // stop the others
        return;
      }
      sum.bytes += bytes;
      sum.without_turns += no_turns ? 1 : 0;
      sum.hours += (x.interaction_end - x.interaction_start) / 3600.0;
      sum.single_user += x.multi_party ? 0 : 1;
      sum.multi_party += x.multi_party ? 1 : 0;
      sum.multi_ending_single += x.ends_single ? 1 : 0;
      for (const auto& seg : x.truth_engagement)
        sum.sed_segments += seg.value == "SED" || seg.value == "EBD";
      ++done;
      if (progress) progress(done, total);
    }
  };
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  SED_RETURN_IF_ERROR(first_error);
  // The corpus says it is synthetic (and how it was made), so that every report and picture of a
  // run on it can say so (sedmon/corpus_provenance.h).
  SED_RETURN_IF_ERROR(
      WriteCorpusProvenance(out_dir, {{"synthetic", true},
                                      {"generator", "train_sed corpus synth (docs/synthetic.md)"},
                                      {"seed", options.seed},
                                      {"interactions", options.interactions},
                                      {"duration_scale", options.duration_scale},
                                      {"cue_strength", options.cue_strength}}));
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = sum;
  return Status::Ok();
}

}  // namespace sed
