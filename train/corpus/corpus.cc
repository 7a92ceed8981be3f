#include "sedmon/corpus.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "dialog.h"
#include "sedmon/elan.h"

namespace sed {
namespace fs = std::filesystem;

namespace {

constexpr const char* kAnnotatorFiles[2] = {"annotator1.eaf", "annotator2.eaf"};

StatusOr<std::vector<Segment>> TierSegments(const ElanDocument& doc, const char* tier_id,
                                            bool required) {
  std::vector<Segment> out;
  const ElanTier* tier = doc.FindTier(tier_id);
  if (tier == nullptr) {
    if (!required) return out;
    std::string found;
    for (const ElanTier& t : doc.tiers) found += (found.empty() ? "" : ", ") + t.id;
    return Status::InvalidArgument(doc.source + ": no tier '" + tier_id +
                                   "' (tiers found: " + (found.empty() ? "none" : found) + ")");
  }
  for (const ElanAnnotation& a : tier->annotations)
    out.push_back({a.start, a.end, a.value, a.line});
  return out;
}

struct Manifest {
  std::array<double, kNumStreams> offset{};
  std::string opensmile_mapping;
};

StatusOr<Manifest> ReadManifest(const std::string& path) {
  Manifest m;
  SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(path));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return Status::InvalidArgument(path + ": not a JSON object");
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() == "clock_offset_s") {
      if (!it->is_object())
        return Status::InvalidArgument(path + ": clock_offset_s must be an object");
      for (auto o = it->begin(); o != it->end(); ++o) {
        auto stream = StreamFromName(o.key());
        if (!stream.ok() || *stream == StreamId::kDialog) {
          return Status::InvalidArgument(path + ": clock_offset_s." + o.key() +
                                         ": expected openface, opensmile or robot");
        }
        if (!o->is_number()) {
          return Status::InvalidArgument(path + ": clock_offset_s." + o.key() +
                                         " must be a number");
        }
        m.offset[StreamIndex(*stream)] = o->get<double>();
      }
    } else if (it.key() == "opensmile_mapping") {
      if (!it->is_string())
        return Status::InvalidArgument(path + ": opensmile_mapping must be a string");
      m.opensmile_mapping = it->get<std::string>();
    } else {
      return Status::InvalidArgument(path + ": unknown key '" + it.key() +
                                     "' (expected clock_offset_s, opensmile_mapping)");
    }
  }
  return m;
}

StatusOr<OpenSmileMapping> ResolveMapping(const std::string& name_or_path,
                                          const std::string& base) {
  if (name_or_path == "default" || name_or_path == "compare") {
    return OpenSmileMapping::Preset(name_or_path);
  }
  fs::path p(name_or_path);
  if (p.is_relative() && !base.empty()) p = fs::path(base) / p;
  SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(p.string()));
  return OpenSmileMapping::FromJson(text, p.string());
}

std::string Join(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& x : v) out += (out.empty() ? "" : ", ") + x;
  return out;
}

}  // namespace

const char* FaceFormatName(FaceFormat f) {
  switch (f) {
    case FaceFormat::kOpenFace:
      return "openface";
    case FaceFormat::kPyFeat:
      return "pyfeat";
    default:
      return "auto";
  }
}

StatusOr<FaceFormat> ParseFaceFormat(const std::string& name) {
  for (FaceFormat f : {FaceFormat::kAuto, FaceFormat::kOpenFace, FaceFormat::kPyFeat}) {
    if (name == FaceFormatName(f)) return f;
  }
  return Status::InvalidArgument("unknown face format '" + name +
                                 "': expected auto, openface or pyfeat");
}

nlohmann::json CorpusReadingJson(const CorpusOptions& options) {
  return {{"dialog_features", DialogFeaturesName(options.dialog)},
          {"label_point", LabelPointName(options.labels.point)},
          {"tbd_cut", TbdCutName(options.labels.tbd_cut)},
          {"merge_gaps", options.labels.merge_short_gaps},
          {"single_annotator", options.labels_from_single_annotator},
          {"opensmile_mapping", options.opensmile_mapping},
          {"face_format", FaceFormatName(options.face_format)},
          {"pyfeat_fps",
           options.pyfeat_fps > 0 ? nlohmann::json(options.pyfeat_fps) : nlohmann::json(nullptr)}};
}

StatusOr<InputMapping> CorpusInputMapping(const CorpusOptions& options) {
  InputMapping input = InputMapping::Default();
  SED_ASSIGN_OR_RETURN(OpenSmileMapping speech, ResolveMapping(options.opensmile_mapping, ""));
  speech.ApplyTo(&input);
  return input;
}

StatusOr<Annotation> AnnotationFromElan(const ElanDocument& doc, std::vector<std::string>* notes) {
  Annotation a;
  a.source = doc.source;
  SED_ASSIGN_OR_RETURN(a.interaction, TierSegments(doc, "Interaction", true));
  SED_ASSIGN_OR_RETURN(a.engagement, TierSegments(doc, "Engagement", true));
  SED_ASSIGN_OR_RETURN(a.turns, TierSegments(doc, "TurnTalk", false));
  SED_ASSIGN_OR_RETURN(a.utterances, TierSegments(doc, "Transcription", false));
  SED_RETURN_IF_ERROR(ValidateAnnotation(a));
  if (notes != nullptr) {
    // A tier under another name (a typo, another scheme) would otherwise be dropped unseen.
    std::string unread;
    for (const ElanTier& t : doc.tiers) {
      if (t.id == "Interaction" || t.id == "Engagement" || t.id == "TurnTalk" ||
          t.id == "Transcription")
        continue;
      unread += (unread.empty() ? "" : ", ") + t.id;
    }
    if (!unread.empty()) {
      notes->push_back(fs::path(doc.source).filename().string() + ": tiers not read: " + unread +
                       " (sedmon reads Interaction, Engagement, TurnTalk, Transcription)");
    }
    for (std::string& n : AnnotationNotes(a)) notes->push_back(std::move(n));
  }
  return a;
}

double InteractionData::duration() const {
  return static_cast<double>(blocks.size()) * kBlockSeconds;
}

StatusOr<std::vector<std::string>> ListInteractions(const std::string& corpus_dir) {
  std::error_code ec;
  if (!fs::is_directory(corpus_dir, ec)) {
    return Status::NotFound("corpus folder " + corpus_dir + " does not exist or is not a folder");
  }
  std::vector<std::string> ids;
  for (const auto& entry : fs::directory_iterator(corpus_dir, ec)) {
    if (entry.is_directory()) ids.push_back(entry.path().filename().string());
  }
  if (ec) return Status::IoError("listing " + corpus_dir + ": " + ec.message());
  std::sort(ids.begin(), ids.end());
  if (ids.empty()) {
    return Status::NotFound("corpus folder " + corpus_dir +
                            " holds no interaction folder (expected <corpus>/<interaction>/...)");
  }
  return ids;
}

StatusOr<InteractionSamples> LoadInteractionSamples(const std::string& corpus_dir,
                                                    const std::string& id,
                                                    const CorpusOptions& options) {
  InteractionSamples out;
  InteractionData& info = out.info;
  info.id = id;
  info.dir = (fs::path(corpus_dir) / id).string();
  std::error_code ec;
  if (!fs::is_directory(info.dir, ec)) {
    return Status::NotFound("interaction " + id + ": no folder " + info.dir);
  }
  auto path_of = [&](const char* name) { return (fs::path(info.dir) / name).string(); };

  Manifest manifest;
  if (fs::exists(path_of("manifest.json"), ec)) {
    SED_ASSIGN_OR_RETURN(manifest, ReadManifest(path_of("manifest.json")));
  }
  const std::string mapping_name =
      manifest.opensmile_mapping.empty() ? options.opensmile_mapping : manifest.opensmile_mapping;
  InputMapping input = InputMapping::Default();
  if (options.raw_columns) {
    input = *options.raw_columns;
  } else {
    SED_ASSIGN_OR_RETURN(OpenSmileMapping speech, ResolveMapping(mapping_name, info.dir));
    speech.ApplyTo(&input);
  }

  std::vector<Sample>& samples = out.samples;
  struct StreamFile {
    StreamId id;
    const char* file;
  };
  for (StreamFile sf :
       {StreamFile{StreamId::kRobot, "robot.csv"}, StreamFile{StreamId::kOpenFace, "openface.csv"},
        StreamFile{StreamId::kOpenSmile, "opensmile.csv"}}) {
    StreamReport& report = info.streams[StreamIndex(sf.id)];
    report.file = path_of(sf.file);
    if (sf.id == StreamId::kOpenFace && fs::exists(path_of("pyfeat.csv"), ec)) {
      // The other face file name, for a corpus written by Py-Feat; two face files would be a guess.
      if (fs::exists(report.file, ec)) {
        return Status::InvalidArgument("interaction " + id +
                                       ": both openface.csv and pyfeat.csv in " + info.dir +
                                       ": keep one face file");
      }
      sf.file = "pyfeat.csv";
      report.file = path_of(sf.file);
    }
    if (!fs::exists(report.file, ec)) {
      info.notes.push_back(std::string(sf.file) + " absent: " + GetStreamInfo(sf.id).name +
                           " features missing");
      continue;
    }
    report.present = true;
    SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(report.file));
    StatusOr<std::vector<Sample>> parsed = Status::Internal("unset");
    switch (sf.id) {
      case StreamId::kRobot:
        parsed = ParseRobotCsv(text, report.file, &report.stats, input, options.bad_rows);
        break;
      case StreamId::kOpenFace: {
        report.face_format = options.face_format;
        if (report.face_format == FaceFormat::kAuto) {
          report.face_format =
              LooksLikePyFeatCsv(text) ? FaceFormat::kPyFeat : FaceFormat::kOpenFace;
        }
        if (report.face_format == FaceFormat::kOpenFace) {
          parsed = ParseOpenFaceCsv(text, report.file, &report.stats, input, options.bad_rows,
                                    options.face_id, options.strict_ranges);
          break;
        }
        if (options.face_id != kDefaultFaceId) {
          return Status::InvalidArgument(report.file + ": face " + std::to_string(options.face_id) +
                                         " asked for, but this is a Py-Feat file: faces are "
                                         "OpenFace's face_id (docs/corpus.md)");
        }
        PyFeatOptions pyfeat;
        pyfeat.fps = options.pyfeat_fps;
        PyFeatFileInfo pyfeat_info;
        parsed = ParsePyFeatCsv(text, report.file, pyfeat, &report.stats, &pyfeat_info, input);
        report.face_fps = pyfeat_info.fps;
        report.face_fps_from_approx_time = pyfeat_info.fps_from_approx_time;
        break;
      }
      default:
        parsed = ParseOpenSmileCsv(text, report.file, input, &report.stats, options.bad_rows);
        break;
    }
    if (!parsed.ok()) return parsed.status();
    if (report.stats.rows == 0 && report.stats.bad_rows == 0) {
      info.notes.push_back(std::string(sf.file) + ": a header and no rows: " +
                           GetStreamInfo(sf.id).name + " features missing");
    }
    for (const StreamFileStats::OutOfRange& o : report.stats.out_of_range) {
      info.notes.push_back(std::string(sf.file) + ": column " + o.column + ": " +
                           std::to_string(o.count) + (o.count == 1 ? " value" : " values") +
                           " outside " + o.tool + "'s documented range " + o.range +
                           ", the first at " + report.file + ":" + std::to_string(o.first_line) +
                           " (read as written; --strict-ranges makes it an error)");
    }
    if (report.face_format == FaceFormat::kPyFeat) {
      char fps[32];
      std::snprintf(fps, sizeof fps, "%.6g", report.face_fps);
      info.notes.push_back(
          std::string(sf.file) + " read as Py-Feat (" + fps + " fps, " +
          (report.face_fps_from_approx_time ? "from approx_time" : "--pyfeat-fps") +
          "): features " + Join(report.stats.missing_features) +
          " missing (Py-Feat's CSV has no gaze and no AU45" +
          (report.stats.missing_columns.empty()
               ? std::string()
               : "; no column " + Join(report.stats.missing_columns)) +
          "); AU values are Py-Feat probabilities, not OpenFace intensities");
    } else if (!report.stats.missing_columns.empty()) {
      // Like an absent file, but for some of its features: the tracker had no such output.
      info.notes.push_back(std::string(sf.file) + ": no column " +
                           Join(report.stats.missing_columns) + ": features " +
                           Join(report.stats.missing_features) + " missing");
    }
    const double offset = manifest.offset[StreamIndex(sf.id)];
    for (Sample& s : *parsed) {
      s.t += offset;
      samples.push_back(s);
    }
    report.samples = static_cast<int64_t>(parsed->size());
  }

  for (int a = 0; a < 2; ++a) {
    const std::string path = path_of(kAnnotatorFiles[a]);
    if (!fs::exists(path, ec)) {
      info.notes.push_back(std::string(kAnnotatorFiles[a]) + " absent");
      continue;
    }
    SED_ASSIGN_OR_RETURN(ElanDocument doc, ReadElanFile(path));
    SED_ASSIGN_OR_RETURN(Annotation annotation, AnnotationFromElan(doc, &info.notes));
    info.annotators[a] = std::move(annotation);
  }
  for (const auto& a : info.annotators)
    info.multi_party = info.multi_party || (a && IsMultiParty(*a));

  // Dialog stream from a TurnTalk tier, over the span of the other streams (or the annotation).
  StreamReport& dialog = info.streams[StreamIndex(StreamId::kDialog)];
  const Annotation* turns_from = nullptr;
  for (int a = 0; a < 2 && turns_from == nullptr; ++a) {
    if (info.annotators[a] && !info.annotators[a]->turns.empty()) {
      turns_from = &*info.annotators[a];
      if (a == 1)
        info.notes.push_back("dialog features from annotator2.eaf (annotator1 has no TurnTalk)");
    }
  }
  if (turns_from == nullptr) {
    info.notes.push_back("no TurnTalk tier: dialog features missing");
  } else {
    double begin = 0, end = 0;
    DialogSpan(samples, turns_from->interaction, &begin, &end);
    const bool by_utterance = options.dialog == DialogFeatures::kUtteranceDuration;
    const bool transcribed = by_utterance && !turns_from->utterances.empty();
    if (by_utterance && !transcribed) {
      info.notes.push_back(
          "no Transcription tier: the TurnTalk turns are the utterances (--dialog "
          "utterance-duration)");
    }
    std::vector<Sample> d =
        DialogSamples(options.dialog, turns_from->turns, turns_from->utterances, begin, end);
    dialog.present = true;
    dialog.file = turns_from->source + (transcribed ? " (TurnTalk, Transcription)" : " (TurnTalk)");
    dialog.samples = static_cast<int64_t>(d.size());
    dialog.stats.rows = dialog.samples;
    dialog.stats.samples = dialog.samples;
    samples.insert(samples.end(), d.begin(), d.end());
  }

  std::stable_sort(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) {
    if (a.t != b.t) return a.t < b.t;
    return static_cast<int>(a.stream) < static_cast<int>(b.stream);
  });
  return out;
}

namespace {

// Extends data->blocks with all-missing blocks to cover [begin, end), and notes how many.
void PadToExtent(double begin, double end, InteractionData* data) {
  std::vector<Block>& blocks = data->blocks;
  const int64_t want_first = BlockIndexOf(begin);
  // The block holding the last instant before `end` (end itself belongs to the next block).
  const int64_t want_last = static_cast<int64_t>(std::ceil(end / kBlockSeconds)) - 1;
  auto missing = [](int64_t index) {
    Block b;
    b.index = index;
    b.features.fill(std::numeric_limits<float>::quiet_NaN());
    return b;
  };
  const int64_t before = std::max<int64_t>(0, blocks.front().index - want_first);
  const int64_t after = std::max<int64_t>(0, want_last - blocks.back().index);
  if (before > 0) {
    std::vector<Block> head;
    head.reserve(static_cast<size_t>(before) + blocks.size());
    for (int64_t k = want_first; k < blocks.front().index; ++k) head.push_back(missing(k));
    head.insert(head.end(), blocks.begin(), blocks.end());
    blocks = std::move(head);
  }
  for (int64_t k = 0; k < after; ++k) blocks.push_back(missing(blocks.back().index + 1));
  if (before > 0 || after > 0) {
    char note[200];
    std::snprintf(note, sizeof note,
                  "annotated interaction has no sample in its first %.1f s and last %.1f s: "
                  "%lld + %lld missing blocks at the edges",
                  static_cast<double>(before) * kBlockSeconds,
                  static_cast<double>(after) * kBlockSeconds, static_cast<long long>(before),
                  static_cast<long long>(after));
    data->notes.push_back(note);
  }
}

}  // namespace

StatusOr<InteractionData> LoadInteraction(const std::string& corpus_dir, const std::string& id,
                                          const CorpusOptions& options) {
  SED_ASSIGN_OR_RETURN(InteractionSamples loaded, LoadInteractionSamples(corpus_dir, id, options));
  InteractionData data = std::move(loaded.info);
  auto blocks = IntegrateAll(std::move(loaded.samples));
  if (!blocks.ok()) return blocks.status().WithContext("interaction " + id);
  data.blocks = std::move(*blocks);
  if (data.blocks.empty()) {
    data.notes.push_back("no samples in any stream: no blocks");
    return data;
  }
  const auto& a1 = data.annotators[0];
  const auto& a2 = data.annotators[1];
  double begin = 0, end = 0;
  if (options.extent == CorpusOptions::Extent::kAnnotation &&
      AnnotatedExtent(a1 ? &*a1 : nullptr, a2 ? &*a2 : nullptr, &begin, &end) && end > begin) {
    PadToExtent(begin, end, &data);
  }
  const int64_t first = data.blocks.front().index;
  const auto count = static_cast<int64_t>(data.blocks.size());
  if (a1 && a2) {
    data.labels = CombineLabels(AnnotatorBlockLabels(*a1, &*a2, first, count, options.labels),
                                AnnotatorBlockLabels(*a2, &*a1, first, count, options.labels));
    data.has_labels = true;
  } else if ((a1 || a2) && options.labels_from_single_annotator) {
    const Annotation& only = a1 ? *a1 : *a2;
    auto l = AnnotatorBlockLabels(only, nullptr, first, count, options.labels);
    data.labels = CombineLabels(l, l);
    if (!a1) data.labels.a1.assign(l.size(), kNotUsable);
    if (!a2) data.labels.a2.assign(l.size(), kNotUsable);
    data.has_labels = true;
    data.notes.push_back("labels from one annotator only (--single-annotator)");
  } else if (a1 || a2) {
    data.notes.push_back(
        "only one annotator: no labels (labels need both; see --single-annotator)");
  }
  return data;
}

StatusOr<std::vector<InteractionData>> LoadCorpus(const std::string& corpus_dir,
                                                  const CorpusOptions& options,
                                                  const ProgressFn& progress,
                                                  std::vector<Status>* errors_out) {
  SED_ASSIGN_OR_RETURN(std::vector<std::string> ids, ListInteractions(corpus_dir));
  if (!options.only.empty()) {
    for (const std::string& want : options.only) {
      if (!std::binary_search(ids.begin(), ids.end(), want)) {
        return Status::NotFound("interaction " + want + " is not in corpus " + corpus_dir);
      }
    }
    ids = options.only;
  }
  for (const std::string& drop : options.exclude) {
    auto it = std::find(ids.begin(), ids.end(), drop);
    if (it == ids.end()) {
      return Status::NotFound("--exclude " + drop + ": no such interaction in corpus " +
                              corpus_dir);
    }
    ids.erase(it);
  }
  if (ids.empty() && !options.exclude.empty()) {
    return Status::InvalidArgument("corpus " + corpus_dir + ": every interaction is excluded");
  }
  const int n = static_cast<int>(ids.size());
  std::vector<std::optional<InteractionData>> results(n);
  std::vector<Status> errors(n);
  std::atomic<int> next{0}, done{0};
  std::mutex progress_mu;
  int threads = options.threads > 0
                    ? options.threads
                    : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, n);
  auto worker = [&] {
    for (int i = next++; i < n; i = next++) {
      auto r = LoadInteraction(corpus_dir, ids[i], options);
      if (r.ok())
        results[i] = std::move(*r);
      else
        errors[i] = r.status();
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mu);
        progress(d, n);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  std::vector<InteractionData> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    if (!errors[i].ok()) {
      if (errors_out == nullptr) return errors[i];  // the first failing interaction, by name order
      errors_out->push_back(errors[i]);
      continue;
    }
    out.push_back(std::move(*results[i]));
  }
  return out;
}

}  // namespace sed
