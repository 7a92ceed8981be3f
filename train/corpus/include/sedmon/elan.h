#pragma once
// ELAN annotation files (EAF 2.7-3.0) as a plain value: tiers with their annotations in seconds.
// The parser is pure (text in, document or error out); every error names the source, the line and
// the XML element that is wrong. Thread-safety: values and free functions; no shared state.
//
// What the parser resolves, so that callers see only (start, end, value) triples:
// - TIME_UNITS must be "milliseconds" (the only unit ELAN writes); times become seconds.
// - Unaligned time slots (TIME_SLOT without TIME_VALUE) get a time by linear interpolation between
//   the nearest aligned slots, as ELAN places them:
//     1. along the chain of annotations of one tier (a Time_Subdivision parent [a, b] split into n
//        unaligned children gives each child (b - a) / n), when the chain starts and ends on
//        aligned slots;
//     2. otherwise by position in TIME_ORDER between the nearest aligned slots before and after it
//        (before the first aligned slot: that slot's time; after the last: the last one's; no
//        aligned slot at all: 0).
// - REF_ANNOTATIONs (reference tiers) take start and end from the annotation they reference,
//   transitively; a cycle of references is an error.
// - Controlled vocabularies: an annotation with a CVE_REF and an empty ANNOTATION_VALUE takes the
//   value of that entry in the CV of its tier's linguistic type (CV_ENTRY text, or for CV_ENTRY_ML
//   the CVE_VALUE whose LANG_REF is the tier's LANG_REF, else the first). An entry of an external
//   CV (not in the file) leaves the value empty.

#include <string>
#include <string_view>
#include <vector>

#include "sedmon/status.h"

namespace sed {

struct ElanAnnotation {
  std::string id;
  double start = 0, end = 0;  // seconds; end >= start
  std::string value;
  int line = 0;  // line of the ALIGNABLE_ANNOTATION / REF_ANNOTATION element
};

struct ElanTier {
  std::string id, linguistic_type, parent_ref, participant, annotator;
  bool is_reference = false;  // holds REF_ANNOTATIONs (times inherited from the parent tier)
  std::vector<ElanAnnotation> annotations;  // sorted by start (stable: document order on ties)
};

struct ElanDocument {
  std::string source;           // file name, for messages
  std::string format;           // FORMAT attribute ("2.8"), or VERSION when FORMAT is absent
  std::vector<ElanTier> tiers;  // in document order

  // nullptr if absent.
  const ElanTier* FindTier(std::string_view id) const;
};

// Parses the text of an EAF file; `source` names it in error messages ("<source>:<line>: ...").
StatusOr<ElanDocument> ParseElan(std::string_view xml, const std::string& source);

// Reads `path` and parses it (source = path).
StatusOr<ElanDocument> ReadElanFile(const std::string& path);

}  // namespace sed
