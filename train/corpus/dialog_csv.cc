#include "sedmon/dialog_csv.h"

#include <charconv>
#include <filesystem>
#include <system_error>

#include "dialog.h"
#include "sedmon/atomic_file.h"
#include "sedmon/corpus.h"
#include "sedmon/elan.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

void AppendTime(double t, std::string* out) {
  char buf[40];
  // The shortest text that std::from_chars reads back as t.
  out->append(buf, std::to_chars(buf, buf + sizeof buf, t).ptr);
}

// The shortest text that reads back as v both as a float and, as sed_stream reads it, as a double
// rounded to a float; else 9 significant digits, which always do.
void AppendValue(float v, std::string* out) {
  char buf[40];
  char* end = std::to_chars(buf, buf + sizeof buf, v).ptr;
  double back = 0;
  std::from_chars(buf, end, back);
  if (static_cast<float>(back) != v) {
    end = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9).ptr;
  }
  out->append(buf, end);
}

// The interaction folder as (corpus folder, id), as LoadInteractionSamples takes it.
void SplitInteractionDir(const std::string& dir, std::string* corpus, std::string* id) {
  fs::path p = fs::path(dir).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();  // "u0001/"
  *id = p.filename().string();
  *corpus = p.has_parent_path() ? p.parent_path().string() : ".";
}

StatusOr<Annotation> TurnsOf(const std::string& eaf) {
  SED_ASSIGN_OR_RETURN(ElanDocument doc, ReadElanFile(eaf));
  if (doc.FindTier("TurnTalk") == nullptr) {
    std::string found;
    for (const ElanTier& t : doc.tiers) found += (found.empty() ? "" : ", ") + t.id;
    return Status::InvalidArgument(
        eaf + ": no TurnTalk tier (tiers found: " + (found.empty() ? "none" : found) +
        "): expected a TurnTalk tier of Robot / User turns");
  }
  SED_ASSIGN_OR_RETURN(Annotation a, AnnotationFromElan(doc));
  if (a.turns.empty()) {
    return Status::InvalidArgument(
        eaf + ": the TurnTalk tier holds no turn: expected Robot / User turns");
  }
  return a;
}

}  // namespace

std::string DialogCsvText(const std::vector<Sample>& samples) {
  const InputMapping columns = InputMapping::Default();
  std::string out = "timestamp";
  for (int f = feat::kRobotSpeaking; f <= feat::kUserSpeechDuration; ++f) {
    out += ',';
    out += columns[f].column;
  }
  out += '\n';
  out.reserve(out.size() + samples.size() * 24);
  for (const Sample& s : samples) {
    AppendTime(s.t, &out);
    for (int i = 0; i < 3; ++i) {
      out += ',';
      AppendValue(s.values[i], &out);
    }
    out += '\n';
  }
  return out;
}

StatusOr<DialogCsvRows> DeriveDialogCsv(const DialogCsvSource& source) {
  DialogCsvRows rows;
  std::vector<Sample> others;
  if (!source.interaction_dir.empty()) {
    std::string corpus, id;
    SplitInteractionDir(source.interaction_dir, &corpus, &id);
    CorpusOptions options;
    options.dialog = source.dialog;
    SED_ASSIGN_OR_RETURN(InteractionSamples loaded, LoadInteractionSamples(corpus, id, options));
    if (source.eaf.empty()) {
      // Exactly the samples predict derives for this folder.
      const StreamReport& dialog = loaded.info.streams[StreamIndex(StreamId::kDialog)];
      if (!dialog.present && source.allow_no_turns) {
        rows.notes.push_back(source.interaction_dir +
                             ": no TurnTalk turn in its annotator files: no DIALOG row");
        rows.no_turns = true;
        return rows;
      }
      if (!dialog.present) {
        return Status::InvalidArgument(
            source.interaction_dir +
            ": neither annotator1.eaf nor annotator2.eaf has a TurnTalk tier: expected an ELAN "
            "file with Robot / User turns (or give one with --eaf)");
      }
      rows.eaf = dialog.file;
      for (Sample& s : loaded.samples) {
        if (s.stream == StreamId::kDialog) rows.samples.push_back(s);
      }
      for (const std::string& note : loaded.info.notes) {
        if (note.find("TurnTalk") != std::string::npos ||
            note.find("Transcription") != std::string::npos)
          rows.notes.push_back(note);
      }
      return rows;
    }
    for (Sample& s : loaded.samples) {
      if (s.stream != StreamId::kDialog) others.push_back(s);
    }
  }
  SED_ASSIGN_OR_RETURN(Annotation a, TurnsOf(source.eaf));
  double begin = 0, end = 0;
  DialogSpan(others, a.interaction, &begin, &end);
  if (source.dialog == DialogFeatures::kUtteranceDuration && a.utterances.empty()) {
    rows.notes.push_back(
        "no Transcription tier: the TurnTalk turns are the utterances (--dialog "
        "utterance-duration)");
  }
  rows.eaf = source.eaf;
  rows.samples = DialogSamples(source.dialog, a.turns, a.utterances, begin, end);
  return rows;
}

Status WriteDialogCsv(const DialogCsvSource& source, const std::string& path, DialogCsvRows* rows) {
  SED_ASSIGN_OR_RETURN(DialogCsvRows derived, DeriveDialogCsv(source));
  SED_RETURN_IF_ERROR(WriteFileAtomically(path, DialogCsvText(derived.samples)));
  if (rows) *rows = std::move(derived);
  return Status::Ok();
}

}  // namespace sed
