#include "sedmon/labels.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "sedmon/features.h"

namespace sed {
namespace {

bool IsSed(const std::string& v) { return v == "SED" || v == "EBD"; }

Status CheckTier(const Annotation& a, const std::vector<Segment>& tier, const char* name,
                 std::initializer_list<const char*> allowed) {
  for (size_t i = 0; i < tier.size(); ++i) {
    const Segment& s = tier[i];
    bool known = allowed.size() == 0;  // no list: any value (Transcription's words)
    for (const char* v : allowed) known = known || s.value == v;
    std::string where = a.source + (s.line > 0 ? ":" + std::to_string(s.line) : "") + ": tier " +
                        name + ", segment " + std::to_string(i + 1) + " [" +
                        std::to_string(s.start) + " s, " + std::to_string(s.end) + " s]";
    if (!known) {
      std::string list;
      for (const char* v : allowed) list += std::string(list.empty() ? "" : ", ") + v;
      return Status::InvalidArgument(where + ": value '" + s.value + "' is not one of " + list);
    }
    if (!(s.start < s.end)) {
      return Status::InvalidArgument(where + ": start is not before end");
    }
  }
  return Status::Ok();
}

std::string Seconds(double t) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3f", t);
  return text;
}

std::string BaseName(const std::string& path) { return path.substr(path.find_last_of('/') + 1); }

// "SED [12.000 s, 14.500 s] (line 40)".
std::string Describe(const Segment& s) {
  return s.value + " [" + Seconds(s.start) + " s, " + Seconds(s.end) + " s]" +
         (s.line > 0 ? " (line " + std::to_string(s.line) + ")" : "");
}

// Every pair (a, b) of a tier's segments that overlap (half-open: touching is not overlapping),
// a starting first; fn returns false to stop.
template <typename Fn>
void ForEachOverlap(const std::vector<Segment>& tier, Fn fn) {
  std::vector<const Segment*> sorted;
  for (const Segment& s : tier) sorted.push_back(&s);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const Segment* a, const Segment* b) { return a->start < b->start; });
  for (size_t i = 0; i < sorted.size(); ++i) {
    for (size_t j = i + 1; j < sorted.size() && sorted[j]->start < sorted[i]->end; ++j) {
      if (!fn(*sorted[i], *sorted[j])) return;
    }
  }
}

bool TbdOverSed(const Segment& a, const Segment& b) {
  return (a.value == "TBD" && IsSed(b.value)) || (b.value == "TBD" && IsSed(a.value));
}

// Index of the segment containing t, or -1. Segments need not be sorted.
const Segment* Containing(const std::vector<Segment>& segments, double t) {
  for (const Segment& s : segments) {
    if (s.start <= t && t < s.end) return &s;
  }
  return nullptr;
}

}  // namespace

Status ValidateAnnotation(const Annotation& annotation) {
  SED_RETURN_IF_ERROR(
      CheckTier(annotation, annotation.interaction, "Interaction", {"Mono", "Multi"}));
  SED_RETURN_IF_ERROR(
      CheckTier(annotation, annotation.engagement, "Engagement", {"SED", "EBD", "TBD", "BD"}));
  SED_RETURN_IF_ERROR(CheckTier(annotation, annotation.turns, "TurnTalk", {"Robot", "User"}));
  SED_RETURN_IF_ERROR(CheckTier(annotation, annotation.utterances, "Transcription", {}));
  Status overlap;
  ForEachOverlap(annotation.engagement, [&](const Segment& a, const Segment& b) {
    if (TbdOverSed(a, b)) return true;
    overlap = Status::InvalidArgument(
        annotation.source + ":" + std::to_string(b.line) + ": tier Engagement: segment " +
        Describe(b) + " overlaps segment " + Describe(a) +
        ": one annotator's Engagement segments must not overlap (the blocks of both would get two "
        "labels); merge or cut them in ELAN");
    return false;
  });
  return overlap;
}

std::vector<std::string> AnnotationNotes(const Annotation& annotation) {
  std::vector<std::string> notes;
  const std::string file = BaseName(annotation.source);
  ForEachOverlap(annotation.engagement, [&](const Segment& a, const Segment& b) {
    if (TbdOverSed(a, b)) {
      notes.push_back(file + ": tier Engagement: " + Describe(a) + " overlaps " + Describe(b) +
                      ": the overlap is cut out as TBD");
    }
    return true;
  });
  for (const auto& [tier, name] : {std::pair{&annotation.interaction, "Interaction"},
                                   std::pair{&annotation.turns, "TurnTalk"}}) {
    ForEachOverlap(*tier, [&, name = name](const Segment& a, const Segment& b) {
      if (a.value == b.value) {
        notes.push_back(file + ": tier " + name + ": " + Describe(a) + " overlaps " + Describe(b));
      }
      return true;
    });
  }
  return notes;
}

std::vector<Segment> MergedEngagement(const std::vector<Segment>& engagement,
                                      const LabelOptions& options) {
  std::vector<Segment> sorted = engagement;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const Segment& a, const Segment& b) { return a.start < b.start; });
  if (!options.merge_short_gaps) return sorted;
  std::vector<Segment> out;
  for (const Segment& s : sorted) {
    // Merge only two consecutive SED/EBD segments separated by a short engaged gap (nothing else
    // lies between them since the list is sorted and the previous one is the last kept).
    if (!out.empty() && IsSed(out.back().value) && IsSed(s.value) && s.start >= out.back().end &&
        s.start - out.back().end < options.merge_gap_seconds) {
      out.back().end = std::max(out.back().end, s.end);
      if (s.value == "EBD")
        out.back().value = "EBD";  // the merged segment keeps the breakdown mark
      continue;
    }
    out.push_back(s);
  }
  return out;
}

const char* LabelPointName(LabelPoint p) { return p == LabelPoint::kEnd ? "end" : "centre"; }
const char* TbdCutName(TbdCut c) { return c == TbdCut::kSpan ? "span" : "segment"; }

StatusOr<LabelPoint> ParseLabelPoint(const std::string& name) {
  if (name == "centre") return LabelPoint::kCentre;
  if (name == "end") return LabelPoint::kEnd;
  return Status::InvalidArgument("label point '" + name + "': expected centre or end");
}

StatusOr<TbdCut> ParseTbdCut(const std::string& name) {
  if (name == "segment") return TbdCut::kSegment;
  if (name == "span") return TbdCut::kSpan;
  return Status::InvalidArgument("TBD cut '" + name + "': expected segment or span");
}

std::vector<int8_t> AnnotatorBlockLabels(const Annotation& annotation, const Annotation* other,
                                         int64_t first_block, int64_t count,
                                         const LabelOptions& options) {
  const std::vector<Segment> engagement = MergedEngagement(annotation.engagement, options);
  double first_bd = std::numeric_limits<double>::infinity();
  for (const Segment& s : engagement) {
    if (s.value == "BD") first_bd = std::min(first_bd, s.start);
  }
  // The span rule's cut: [earliest TBD start, latest TBD end) over both annotators; empty when
  // neither has a TBD (start > end).
  double span_start = std::numeric_limits<double>::infinity();
  double span_end = -std::numeric_limits<double>::infinity();
  if (options.tbd_cut == TbdCut::kSpan) {
    for (const Annotation* a : {&annotation, other}) {
      if (a == nullptr) continue;
      for (const Segment& s : MergedEngagement(a->engagement, options)) {
        if (s.value != "TBD") continue;
        span_start = std::min(span_start, s.start);
        span_end = std::max(span_end, s.end);
      }
    }
  }
  const double offset = options.point == LabelPoint::kEnd ? 1.0 : 0.5;
  std::vector<int8_t> out(static_cast<size_t>(std::max<int64_t>(count, 0)), kNotUsable);
  for (int64_t k = 0; k < count; ++k) {
    const double c = (static_cast<double>(first_block + k) + offset) * kBlockSeconds;
    if (Containing(annotation.interaction, c) == nullptr) continue;
    if (c >= first_bd) continue;
    if (span_start <= c && c < span_end) continue;
    const Segment* e = Containing(engagement, c);
    if (e != nullptr && e->value == "TBD") continue;
    out[k] = (e != nullptr && IsSed(e->value)) ? 1 : 0;
  }
  return out;
}

bool AnnotatedExtent(const Annotation* a1, const Annotation* a2, double* begin, double* end) {
  bool any = false;
  auto cover = [&](const std::vector<Segment>& segments) {
    for (const Segment& s : segments) {
      *begin = any ? std::min(*begin, s.start) : s.start;
      *end = any ? std::max(*end, s.end) : s.end;
      any = true;
    }
  };
  for (const Annotation* a : {a1, a2})
    if (a != nullptr) cover(a->interaction);
  if (any) return true;
  for (const Annotation* a : {a1, a2}) {
    if (a == nullptr) continue;
    cover(a->engagement);
    cover(a->turns);
    cover(a->utterances);
  }
  return any;
}

BlockLabels CombineLabels(std::vector<int8_t> a1, std::vector<int8_t> a2) {
  BlockLabels out;
  const size_t n = std::min(a1.size(), a2.size());
  a1.resize(n);
  a2.resize(n);
  out.usable.assign(n, 0);
  out.label.assign(n, kNoLabel);
  for (size_t i = 0; i < n; ++i) {
    out.usable[i] = (a1[i] >= 0 && a2[i] >= 0) ? 1 : 0;
    if (out.usable[i] && a1[i] == a2[i]) out.label[i] = a1[i];
  }
  out.a1 = std::move(a1);
  out.a2 = std::move(a2);
  return out;
}

KappaResult CohensKappa(const std::vector<int8_t>& a, const std::vector<int8_t>& b) {
  KappaResult r;
  int64_t n11 = 0, n10 = 0, n01 = 0, n00 = 0;
  const size_t n = std::min(a.size(), b.size());
  for (size_t i = 0; i < n; ++i) {
    if (a[i] < 0 || b[i] < 0) continue;
    if (a[i] && b[i])
      ++n11;
    else if (a[i])
      ++n10;
    else if (b[i])
      ++n01;
    else
      ++n00;
  }
  r.n = n11 + n10 + n01 + n00;
  if (r.n == 0) {
    r.kappa = std::numeric_limits<double>::quiet_NaN();
    return r;
  }
  const double N = static_cast<double>(r.n);
  r.observed = (n11 + n00) / N;
  const double pa = (n11 + n10) / N, pb = (n11 + n01) / N;
  r.expected = pa * pb + (1 - pa) * (1 - pb);
  r.kappa = r.expected >= 1.0 ? std::numeric_limits<double>::quiet_NaN()
                              : (r.observed - r.expected) / (1.0 - r.expected);
  return r;
}

bool IsMultiParty(const Annotation& annotation) {
  for (const Segment& s : annotation.interaction) {
    if (s.value == "Multi") return true;
  }
  return false;
}

}  // namespace sed
