#include "sedmon/corpus_report.h"

#include <charconv>
#include <cmath>
#include <iomanip>

#include "sedmon/features.h"

namespace sed {
namespace {

void MeanSd(const std::vector<double>& v, double* mean, double* sd) {
  *mean = 0;
  *sd = 0;
  if (v.empty()) return;
  for (double x : v) *mean += x;
  *mean /= v.size();
  if (v.size() < 2) return;
  double ss = 0;
  for (double x : v) ss += (x - *mean) * (x - *mean);
  *sd = std::sqrt(ss / (v.size() - 1));
}

void AppendLabel(std::string* line, int8_t v) {
  line->push_back(',');
  if (v >= 0) line->push_back(static_cast<char>('0' + v));
}

}  // namespace

void WriteBlocksCsv(const std::vector<InteractionData>& corpus, std::ostream& out) {
  std::string line = "interaction,t,usable,label_a1,label_a2,annotated";
  for (const std::string& name : BlockFeatureNames()) line += "," + name;
  line += '\n';
  out << line;
  char buf[64];
  for (const InteractionData& d : corpus) {
    for (size_t k = 0; k < d.blocks.size(); ++k) {
      const Block& b = d.blocks[k];
      line.clear();
      line += d.id;
      line.push_back(',');
      auto r = std::to_chars(buf, buf + sizeof buf, b.start());
      line.append(buf, r.ptr);
      line.push_back(',');
      line.push_back(d.has_labels && d.labels.usable[k] ? '1' : '0');
      AppendLabel(&line, d.has_labels ? d.labels.a1[k] : kNotUsable);
      AppendLabel(&line, d.has_labels ? d.labels.a2[k] : kNotUsable);
      AppendLabel(&line, d.has_labels ? d.labels.label[k] : kNoLabel);
      for (float v : b.features) {
        line.push_back(',');
        if (!std::isnan(v)) {
          auto rv = std::to_chars(buf, buf + sizeof buf, v);
          line.append(buf, rv.ptr);
        }
      }
      line.push_back('\n');
      out << line;
    }
  }
}

CorpusStats ComputeCorpusStats(const std::vector<InteractionData>& corpus) {
  CorpusStats st;
  st.interactions = static_cast<int>(corpus.size());
  std::vector<double> durations, sed_durations;
  double sed_segments = 0;
  int annotator_files = 0;
  std::vector<int8_t> all_a1, all_a2, merged_a1, merged_a2;
  std::array<int64_t, kNumStreams> missing_blocks{}, present_files{};
  LabelOptions merge;
  merge.merge_short_gaps = true;
  int64_t sed_blocks = 0;
  for (const InteractionData& d : corpus) {
    (d.multi_party ? st.multi_party : st.single_party)++;
    if (const StreamReport& face = d.streams[StreamIndex(StreamId::kOpenFace)]; face.present) {
      st.face_rows.push_back({d.id, FaceFormatName(face.face_format), face.stats.rows,
                              face.stats.rows_no_face, face.stats.rows_other_face});
      (face.face_format == FaceFormat::kPyFeat ? st.pyfeat_files : st.openface_files)++;
      st.face_rows_total.rows += face.stats.rows;
      st.face_rows_total.no_face += face.stats.rows_no_face;
      st.face_rows_total.other_face += face.stats.rows_other_face;
    }
    durations.push_back(d.duration());
    st.blocks += static_cast<int64_t>(d.blocks.size());
    for (int s = 0; s < kNumStreams; ++s) {
      present_files[s] += d.streams[s].present ? 1 : 0;
      for (const Block& b : d.blocks) missing_blocks[s] += b.samples[s] == 0 ? 1 : 0;
    }
    for (const auto& a : d.annotators) {
      if (!a) continue;
      ++annotator_files;
      for (const Segment& seg : a->engagement) {
        if (seg.value == "SED" || seg.value == "EBD") {
          sed_segments += 1;
          sed_durations.push_back(seg.end - seg.start);
        }
      }
    }
    for (const std::string& note : d.notes) st.notes.push_back(d.id + ": " + note);
    if (!d.has_labels || d.blocks.empty()) continue;
    ++st.labelled;
    for (size_t k = 0; k < d.blocks.size(); ++k) {
      st.usable_blocks += d.labels.usable[k];
      if (d.labels.label[k] != kNoLabel) {
        ++st.labelled_blocks;
        sed_blocks += d.labels.label[k];
      }
    }
    all_a1.insert(all_a1.end(), d.labels.a1.begin(), d.labels.a1.end());
    all_a2.insert(all_a2.end(), d.labels.a2.begin(), d.labels.a2.end());
    if (d.annotators[0] && d.annotators[1]) {
      const int64_t first = d.blocks.front().index;
      const auto n = static_cast<int64_t>(d.blocks.size());
      auto m1 = AnnotatorBlockLabels(*d.annotators[0], &*d.annotators[1], first, n, merge);
      auto m2 = AnnotatorBlockLabels(*d.annotators[1], &*d.annotators[0], first, n, merge);
      merged_a1.insert(merged_a1.end(), m1.begin(), m1.end());
      merged_a2.insert(merged_a2.end(), m2.begin(), m2.end());
    }
  }
  MeanSd(durations, &st.duration_mean_s, &st.duration_sd_s);
  for (double x : durations) st.hours += x / 3600.0;
  MeanSd(sed_durations, &st.sed_duration_mean_s, &st.sed_duration_sd_s);
  st.sed_segments_per_interaction = annotator_files ? sed_segments / annotator_files * 1.0 : 0;
  st.sed_fraction = st.labelled_blocks ? static_cast<double>(sed_blocks) / st.labelled_blocks : 0;
  st.usable_fraction = st.blocks ? static_cast<double>(st.usable_blocks) / st.blocks : 0;
  // Kappa over blocks both annotators find usable (CohensKappa skips negatives).
  auto usable_only = [](std::vector<int8_t> a, const std::vector<int8_t>& b) {
    for (size_t i = 0; i < a.size(); ++i)
      if (b[i] < 0) a[i] = -1;
    return a;
  };
  st.kappa = CohensKappa(usable_only(all_a1, all_a2), all_a2).kappa;
  st.kappa_merged = CohensKappa(usable_only(merged_a1, merged_a2), merged_a2).kappa;
  for (StreamId id : kAllStreams) {
    const int s = StreamIndex(id);
    st.stream_names.push_back(GetStreamInfo(id).name);
    st.stream_missing_blocks.push_back(
        st.blocks ? static_cast<double>(missing_blocks[s]) / st.blocks : 0);
    st.stream_present_files.push_back(
        st.interactions ? static_cast<double>(present_files[s]) / st.interactions : 0);
  }
  return st;
}

nlohmann::json CorpusStatsToJson(const CorpusStats& st) {
  nlohmann::json streams = nlohmann::json::object();
  for (size_t s = 0; s < st.stream_names.size(); ++s) {
    streams[st.stream_names[s]] = {{"blocks_without_sample", st.stream_missing_blocks[s]},
                                   {"interactions_with_file", st.stream_present_files[s]}};
  }
  nlohmann::json per_interaction = nlohmann::json::array();
  for (const CorpusStats::FaceRows& r : st.face_rows) {
    per_interaction.push_back({{"id", r.id},
                               {"format", r.format},
                               {"rows", r.rows},
                               {"no_face", r.no_face},
                               {"other_face", r.other_face}});
  }
  const CorpusStats::FaceRows& total = st.face_rows_total;
  return {{"interactions", st.interactions},
          {"openface_rows_dropped",
           {{"rows", total.rows},
            {"no_face", total.no_face},
            {"other_face", total.other_face},
            {"files", {{"openface", st.openface_files}, {"pyfeat", st.pyfeat_files}}},
            {"per_interaction", per_interaction}}},
          {"single_party", st.single_party},
          {"multi_party", st.multi_party},
          {"labelled_interactions", st.labelled},
          {"hours", st.hours},
          {"duration_s", {{"mean", st.duration_mean_s}, {"sd", st.duration_sd_s}}},
          {"sed_segments_per_interaction", st.sed_segments_per_interaction},
          {"sed_duration_s", {{"mean", st.sed_duration_mean_s}, {"sd", st.sed_duration_sd_s}}},
          {"sed_fraction", st.sed_fraction},
          {"usable_fraction", st.usable_fraction},
          {"blocks", st.blocks},
          {"usable_blocks", st.usable_blocks},
          {"labelled_blocks", st.labelled_blocks},
          {"kappa", std::isnan(st.kappa) ? nlohmann::json(nullptr) : nlohmann::json(st.kappa)},
          {"kappa_merged_gaps_1s",
           std::isnan(st.kappa_merged) ? nlohmann::json(nullptr) : nlohmann::json(st.kappa_merged)},
          {"streams", streams},
          {"notes", st.notes}};
}

void PrintCorpusStats(const CorpusStats& st, std::ostream& out) {
  out << std::fixed;
  out << "interactions            " << st.interactions << " (" << st.single_party
      << " single-user, " << st.multi_party << " multi-party; " << st.labelled << " labelled)\n";
  out << std::setprecision(2) << "total duration          " << st.hours << " h\n";
  out << std::setprecision(1) << "duration per interaction " << st.duration_mean_s / 60 << " +- "
      << st.duration_sd_s / 60 << " min\n";
  out << std::setprecision(2) << "SED segments / interaction " << st.sed_segments_per_interaction
      << " (per annotator)\n";
  out << std::setprecision(1) << "SED duration            " << st.sed_duration_mean_s << " +- "
      << st.sed_duration_sd_s << " s\n";
  out << std::setprecision(1) << "SED share of labelled time " << 100 * st.sed_fraction << " %\n";
  out << "usable blocks           " << st.usable_blocks << " of " << st.blocks << " ("
      << 100 * st.usable_fraction << " %), labelled (annotators agree) " << st.labelled_blocks
      << "\n";
  out << std::setprecision(3) << "Cohen's kappa (500 ms)  " << st.kappa
      << " ; after merging engaged gaps < 1 s: " << st.kappa_merged << "\n";
  out << "missing data per stream (blocks without a sample / interactions with the file):\n";
  for (size_t s = 0; s < st.stream_names.size(); ++s) {
    out << "  " << std::left << std::setw(10) << st.stream_names[s] << std::right
        << std::setprecision(1) << std::setw(6) << 100 * st.stream_missing_blocks[s] << " %   "
        << std::setw(6) << 100 * st.stream_present_files[s] << " %\n";
  }
  const CorpusStats::FaceRows& face = st.face_rows_total;
  if (st.pyfeat_files > 0) {
    out << "face files read as      " << st.openface_files << " OpenFace, " << st.pyfeat_files
        << " Py-Feat\n";
  }
  if (face.rows > 0) {
    // The reasons of the formats present (docs/corpus.md).
    const bool of = st.openface_files > 0, pf = st.pyfeat_files > 0;
    const std::string no_face = std::string(of ? "success 0" : "") + (of && pf ? "; " : "") +
                                (pf ? "Py-Feat: no face or FaceScore < 0.5" : "");
    const std::string other = std::string(of ? "face_id != 0" : "") + (of && pf ? "; " : "") +
                              (pf ? "Py-Feat: not the tracked face" : "");
    out << std::setprecision(1) << "openface rows dropped   " << face.no_face << " no face ("
        << no_face << "), " << face.other_face << " another face (" << other << "), of "
        << face.rows << " rows ("
        << 100.0 * static_cast<double>(face.no_face + face.other_face) / face.rows
        << " %; per interaction: --json)\n";
  }
  if (!st.notes.empty()) {
    out << "notes (" << st.notes.size() << "):\n";
    size_t shown = 0;
    for (const std::string& n : st.notes) {
      if (++shown > 20) {
        out << "  ... " << st.notes.size() - 20 << " more (see --json)\n";
        break;
      }
      out << "  " << n << "\n";
    }
  }
}

}  // namespace sed
