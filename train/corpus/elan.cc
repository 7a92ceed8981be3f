#include "sedmon/elan.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <pugixml.hpp>
#include <unordered_map>

#include "sedmon/stream_csv.h"

namespace sed {
namespace {

constexpr double kMsPerSecond = 1000.0;

// Maps byte offsets of the buffer to 1-based line numbers.
class LineIndex {
 public:
  explicit LineIndex(std::string_view text) {
    for (size_t i = 0; i < text.size(); ++i) {
      if (text[i] == '\n') newlines_.push_back(i);
    }
  }
  int Line(ptrdiff_t offset) const {
    if (offset < 0) return 0;
    return static_cast<int>(
               std::upper_bound(newlines_.begin(), newlines_.end(), static_cast<size_t>(offset)) -
               newlines_.begin()) +
           1;
  }

 private:
  std::vector<size_t> newlines_;
};

struct Slot {
  std::string_view id;
  double ms = 0;
  bool aligned = false;  // TIME_VALUE given
  bool placed = false;   // time known (aligned or interpolated)
};

// An annotation before the times of references are resolved.
struct RawAnnotation {
  int tier = 0;
  bool is_ref = false;
  int slot1 = -1, slot2 = -1;  // alignable
  std::string_view ref;        // reference
  int line = 0;
  ElanAnnotation out;
};

enum class Resolve : char { kTodo, kActive, kDone };

class Parser {
 public:
  Parser(std::string_view xml, const std::string& source)
      : xml_(xml), source_(source), lines_(xml) {}

  StatusOr<ElanDocument> Run();

 private:
  int LineOf(const pugi::xml_node& node) const { return lines_.Line(node.offset_debug()); }
  Status Error(const pugi::xml_node& node, const std::string& what) const {
    return Status::InvalidArgument(source_ + ":" + std::to_string(LineOf(node)) + ": " + what);
  }
  // "<ELEMENT ID>" for messages.
  static std::string Describe(const pugi::xml_node& node, const char* id_attr) {
    std::string s = node.name();
    const char* id = node.attribute(id_attr).value();
    if (*id) s += std::string(" ") + id_attr + "=\"" + id + "\"";
    return s;
  }

  Status ReadTimeOrder(const pugi::xml_node& root);
  Status ReadVocabularies(const pugi::xml_node& root);
  Status ReadTiers(const pugi::xml_node& root, ElanDocument* doc);
  void PlaceUnalignedSlots();
  Status ResolveReferences();

  std::string_view xml_;
  const std::string& source_;
  LineIndex lines_;

  std::vector<Slot> slots_;
  std::unordered_map<std::string_view, int> slot_index_;
  // CV id -> CVE_ID -> entry node (CV_ENTRY or CV_ENTRY_ML).
  std::unordered_map<std::string_view, std::unordered_map<std::string_view, pugi::xml_node>> cvs_;
  // linguistic type id -> CV id.
  std::unordered_map<std::string_view, std::string_view> type_cv_;
  std::vector<RawAnnotation> anns_;
  std::unordered_map<std::string_view, int> ann_index_;
};

Status ParseMs(std::string_view text, double* ms) {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  while (!text.empty() && text.back() == ' ') text.remove_suffix(1);
  double v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v) ||
      v < 0) {
    return Status::InvalidArgument("expected a non-negative number of milliseconds");
  }
  *ms = v;
  return Status::Ok();
}

Status Parser::ReadTimeOrder(const pugi::xml_node& root) {
  for (pugi::xml_node ts : root.child("TIME_ORDER").children("TIME_SLOT")) {
    pugi::xml_attribute id = ts.attribute("TIME_SLOT_ID");
    if (!id) return Error(ts, "TIME_SLOT: missing attribute TIME_SLOT_ID");
    Slot slot;
    slot.id = id.value();
    if (pugi::xml_attribute value = ts.attribute("TIME_VALUE")) {
      if (!ParseMs(value.value(), &slot.ms).ok()) {
        return Error(ts, Describe(ts, "TIME_SLOT_ID") + ": TIME_VALUE \"" + value.value() +
                             "\": expected a non-negative number of milliseconds");
      }
      slot.aligned = slot.placed = true;
    }
    if (!slot_index_.emplace(slot.id, static_cast<int>(slots_.size())).second) {
      return Error(ts, Describe(ts, "TIME_SLOT_ID") + ": duplicate TIME_SLOT_ID");
    }
    slots_.push_back(slot);
  }
  return Status::Ok();
}

Status Parser::ReadVocabularies(const pugi::xml_node& root) {
  for (pugi::xml_node lt : root.children("LINGUISTIC_TYPE")) {
    const char* cv = lt.attribute("CONTROLLED_VOCABULARY_REF").value();
    if (*cv) type_cv_[lt.attribute("LINGUISTIC_TYPE_ID").value()] = cv;
  }
  for (pugi::xml_node cv : root.children("CONTROLLED_VOCABULARY")) {
    auto& entries = cvs_[cv.attribute("CV_ID").value()];
    for (pugi::xml_node e : cv.children()) {
      if (std::strcmp(e.name(), "CV_ENTRY") != 0 && std::strcmp(e.name(), "CV_ENTRY_ML") != 0) {
        continue;
      }
      const char* id = e.attribute("CVE_ID").value();
      if (*id) entries.emplace(id, e);
    }
  }
  return Status::Ok();
}

// The value of a CV entry: CV_ENTRY's text; CV_ENTRY_ML's CVE_VALUE in `lang`, else the first.
std::string EntryValue(const pugi::xml_node& entry, std::string_view lang) {
  if (std::strcmp(entry.name(), "CV_ENTRY") == 0) return entry.child_value();
  pugi::xml_node first = entry.child("CVE_VALUE");
  for (pugi::xml_node v : entry.children("CVE_VALUE")) {
    if (!lang.empty() && lang == v.attribute("LANG_REF").value()) return v.child_value();
  }
  return first.child_value();
}

Status Parser::ReadTiers(const pugi::xml_node& root, ElanDocument* doc) {
  for (pugi::xml_node tier_node : root.children("TIER")) {
    ElanTier tier;
    pugi::xml_attribute id = tier_node.attribute("TIER_ID");
    if (!id || !*id.value()) return Error(tier_node, "TIER: missing attribute TIER_ID");
    tier.id = id.value();
    if (doc->FindTier(tier.id) != nullptr) {
      return Error(tier_node, Describe(tier_node, "TIER_ID") + ": duplicate TIER_ID");
    }
    tier.linguistic_type = tier_node.attribute("LINGUISTIC_TYPE_REF").value();
    tier.parent_ref = tier_node.attribute("PARENT_REF").value();
    tier.participant = tier_node.attribute("PARTICIPANT").value();
    tier.annotator = tier_node.attribute("ANNOTATOR").value();
    const std::string_view lang = tier_node.attribute("LANG_REF").value();
    const std::unordered_map<std::string_view, pugi::xml_node>* cv = nullptr;
    if (auto t = type_cv_.find(tier.linguistic_type); t != type_cv_.end()) {
      if (auto c = cvs_.find(t->second); c != cvs_.end()) cv = &c->second;
    }
    const int tier_index = static_cast<int>(doc->tiers.size());

    for (pugi::xml_node wrapper : tier_node.children("ANNOTATION")) {
      pugi::xml_node a = wrapper.first_child();
      while (a && a.type() != pugi::node_element) a = a.next_sibling();
      if (!a) return Error(wrapper, "ANNOTATION in TIER \"" + tier.id + "\" is empty");
      RawAnnotation raw;
      raw.tier = tier_index;
      raw.line = LineOf(a);
      const std::string what = Describe(a, "ANNOTATION_ID") + " in TIER \"" + tier.id + "\"";
      if (std::strcmp(a.name(), "ALIGNABLE_ANNOTATION") == 0) {
        for (int k = 0; k < 2; ++k) {
          const char* attr = k == 0 ? "TIME_SLOT_REF1" : "TIME_SLOT_REF2";
          pugi::xml_attribute ref = a.attribute(attr);
          if (!ref) return Error(a, what + ": missing attribute " + attr);
          auto it = slot_index_.find(ref.value());
          if (it == slot_index_.end()) {
            return Error(a, what + ": " + attr + " \"" + ref.value() +
                                "\" is not a TIME_SLOT of TIME_ORDER");
          }
          (k == 0 ? raw.slot1 : raw.slot2) = it->second;
        }
      } else if (std::strcmp(a.name(), "REF_ANNOTATION") == 0) {
        raw.is_ref = true;
        tier.is_reference = true;
        pugi::xml_attribute ref = a.attribute("ANNOTATION_REF");
        if (!ref) return Error(a, what + ": missing attribute ANNOTATION_REF");
        raw.ref = ref.value();
      } else {
        return Error(a, std::string("ANNOTATION in TIER \"") + tier.id + "\": unexpected element " +
                            a.name() + ", expected ALIGNABLE_ANNOTATION or REF_ANNOTATION");
      }
      pugi::xml_attribute ann_id = a.attribute("ANNOTATION_ID");
      if (!ann_id || !*ann_id.value()) return Error(a, what + ": missing attribute ANNOTATION_ID");
      raw.out.id = ann_id.value();
      raw.out.line = raw.line;
      raw.out.value = a.child_value("ANNOTATION_VALUE");
      if (raw.out.value.empty() && cv != nullptr) {
        const char* cve = a.attribute("CVE_REF").value();
        if (*cve) {
          if (auto e = cv->find(cve); e != cv->end()) raw.out.value = EntryValue(e->second, lang);
        }
      }
      if (!ann_index_.emplace(ann_id.value(), static_cast<int>(anns_.size())).second) {
        return Error(a, what + ": duplicate ANNOTATION_ID");
      }
      anns_.push_back(std::move(raw));
    }
    doc->tiers.push_back(std::move(tier));
  }
  return Status::Ok();
}

void Parser::PlaceUnalignedSlots() {
  // 1. Chains of one tier's annotations, slot1 -> slot2, from an aligned slot to an aligned slot.
  std::unordered_map<int64_t, int> next;  // (tier, slot1) -> slot2
  auto key = [](int tier, int slot) { return (static_cast<int64_t>(tier) << 32) | slot; };
  for (const RawAnnotation& a : anns_) {
    if (!a.is_ref) next.emplace(key(a.tier, a.slot1), a.slot2);
  }
  std::vector<int> path;
  for (const RawAnnotation& a : anns_) {
    if (a.is_ref || !slots_[a.slot1].aligned || slots_[a.slot2].aligned) continue;
    path.assign({a.slot1, a.slot2});
    bool closed = false;
    while (path.size() <= slots_.size() + 1) {
      auto it = next.find(key(a.tier, path.back()));
      if (it == next.end()) break;
      path.push_back(it->second);
      if (slots_[it->second].aligned) {
        closed = true;
        break;
      }
    }
    if (!closed) continue;
    const double t0 = slots_[path.front()].ms, t1 = slots_[path.back()].ms;
    const double n = static_cast<double>(path.size() - 1);
    for (size_t k = 1; k + 1 < path.size(); ++k) {
      Slot& s = slots_[path[k]];
      if (s.placed) continue;
      s.ms = t0 + (t1 - t0) * static_cast<double>(k) / n;
      s.placed = true;
    }
  }
  // 2. The rest by position in TIME_ORDER between aligned slots.
  int prev = -1;
  for (int i = 0; i <= static_cast<int>(slots_.size()); ++i) {
    if (i < static_cast<int>(slots_.size()) && !slots_[i].aligned) continue;
    for (int k = prev + 1; k < i; ++k) {
      Slot& s = slots_[k];
      if (s.placed) continue;
      if (prev < 0 && i == static_cast<int>(slots_.size())) {
        s.ms = 0;
      } else if (prev < 0) {
        s.ms = slots_[i].ms;
      } else if (i == static_cast<int>(slots_.size())) {
        s.ms = slots_[prev].ms;
      } else {
        s.ms = slots_[prev].ms + (slots_[i].ms - slots_[prev].ms) * (k - prev) / (i - prev);
      }
      s.placed = true;
    }
    prev = i;
  }
}

Status Parser::ResolveReferences() {
  std::vector<Resolve> state(anns_.size(), Resolve::kTodo);
  for (size_t i = 0; i < anns_.size(); ++i) {
    if (!anns_[i].is_ref) state[i] = Resolve::kDone;
  }
  std::vector<int> chain;
  for (size_t i = 0; i < anns_.size(); ++i) {
    if (state[i] == Resolve::kDone) continue;
    // Walk up the references to a resolved annotation, then give the times back down.
    chain.assign({static_cast<int>(i)});
    state[i] = Resolve::kActive;
    while (true) {
      const RawAnnotation& a = anns_[chain.back()];
      auto it = ann_index_.find(a.ref);
      if (it == ann_index_.end()) {
        return Status::InvalidArgument(source_ + ":" + std::to_string(a.line) +
                                       ": REF_ANNOTATION ANNOTATION_ID=\"" + a.out.id +
                                       "\": ANNOTATION_REF \"" + std::string(a.ref) +
                                       "\" is not an annotation of this file");
      }
      const int target = it->second;
      if (state[target] == Resolve::kDone) break;
      if (state[target] == Resolve::kActive) {
        return Status::InvalidArgument(
            source_ + ":" + std::to_string(a.line) + ": REF_ANNOTATION ANNOTATION_ID=\"" +
            a.out.id + "\": cycle of ANNOTATION_REF through \"" + anns_[target].out.id + "\"");
      }
      state[target] = Resolve::kActive;
      chain.push_back(target);
    }
    const ElanAnnotation& base = anns_[ann_index_.find(anns_[chain.back()].ref)->second].out;
    for (int k : chain) {
      anns_[k].out.start = base.start;
      anns_[k].out.end = base.end;
      state[k] = Resolve::kDone;
    }
  }
  return Status::Ok();
}

StatusOr<ElanDocument> Parser::Run() {
  pugi::xml_document xml_doc;
  pugi::xml_parse_result result =
      xml_doc.load_buffer(xml_.data(), xml_.size(), pugi::parse_default, pugi::encoding_auto);
  if (!result) {
    return Status::InvalidArgument(source_ + ":" + std::to_string(lines_.Line(result.offset)) +
                                   ": malformed XML: " + result.description());
  }
  pugi::xml_node root = xml_doc.document_element();
  if (std::strcmp(root.name(), "ANNOTATION_DOCUMENT") != 0) {
    return Status::InvalidArgument(source_ + ":" + std::to_string(LineOf(root)) +
                                   ": root element is <" + root.name() +
                                   ">, expected <ANNOTATION_DOCUMENT> (an ELAN .eaf file)");
  }
  ElanDocument doc;
  doc.source = source_;
  doc.format = root.attribute("FORMAT").value();
  if (doc.format.empty()) doc.format = root.attribute("VERSION").value();

  pugi::xml_node header = root.child("HEADER");
  if (pugi::xml_attribute units = header.attribute("TIME_UNITS")) {
    if (std::strcmp(units.value(), "milliseconds") != 0) {
      return Error(header, std::string("HEADER: TIME_UNITS \"") + units.value() +
                               "\" is not supported, expected \"milliseconds\"");
    }
  }
  SED_RETURN_IF_ERROR(ReadTimeOrder(root));
  SED_RETURN_IF_ERROR(ReadVocabularies(root));
  SED_RETURN_IF_ERROR(ReadTiers(root, &doc));
  PlaceUnalignedSlots();

  for (RawAnnotation& a : anns_) {
    if (a.is_ref) continue;
    a.out.start = slots_[a.slot1].ms / kMsPerSecond;
    a.out.end = slots_[a.slot2].ms / kMsPerSecond;
    if (a.out.end < a.out.start) {
      return Status::InvalidArgument(
          source_ + ":" + std::to_string(a.line) + ": ALIGNABLE_ANNOTATION ANNOTATION_ID=\"" +
          a.out.id + "\" in TIER \"" + doc.tiers[a.tier].id + "\": ends before it starts (" +
          std::string(slots_[a.slot1].id) + " = " + std::to_string(slots_[a.slot1].ms) + " ms, " +
          std::string(slots_[a.slot2].id) + " = " + std::to_string(slots_[a.slot2].ms) + " ms)");
    }
  }
  SED_RETURN_IF_ERROR(ResolveReferences());

  for (RawAnnotation& a : anns_) doc.tiers[a.tier].annotations.push_back(std::move(a.out));
  for (ElanTier& tier : doc.tiers) {
    std::stable_sort(
        tier.annotations.begin(), tier.annotations.end(),
        [](const ElanAnnotation& x, const ElanAnnotation& y) { return x.start < y.start; });
  }
  return doc;
}

}  // namespace

const ElanTier* ElanDocument::FindTier(std::string_view id) const {
  for (const ElanTier& t : tiers) {
    if (t.id == id) return &t;
  }
  return nullptr;
}

StatusOr<ElanDocument> ParseElan(std::string_view xml, const std::string& source) {
  Parser parser(xml, source);
  return parser.Run();
}

StatusOr<ElanDocument> ReadElanFile(const std::string& path) {
  SED_ASSIGN_OR_RETURN(std::string text, ReadWholeFile(path));
  return ParseElan(text, path);
}

}  // namespace sed
