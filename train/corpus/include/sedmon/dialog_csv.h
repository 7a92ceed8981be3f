#pragma once
// dialog.csv (docs/corpus.md, "dialog.csv"): the DIALOG stream as the robot's dialog manager
// appends it and `sed_stream --dialog` follows it. A header
// `timestamp,robot_speaking,robot_speech_duration, user_speech_duration` (the DIALOG source columns
// that Welcome.schema names) and one row per sample, in the definition the model was trained on
// (Welcome.dialog_features). Offline the rows come from an interaction's ELAN file through the one
// derivation, DialogSamples (train/corpus/dialog.h), over the span `train_sed predict` derives them
// over, so that streaming the file gives predict's decisions. Written by `train_sed corpus synth`
// for every interaction and by `train_sed dialog-csv`; training and predict do not read it (they
// derive the same rows from the .eaf). Thread-safety: functions of their arguments; distinct files
// may be written concurrently.

#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

// The file's text for DIALOG samples in time order: each time reads back (std::from_chars, as
// sed_stream reads it) as the same double, each value as the same float.
std::string DialogCsvText(const std::vector<Sample>& samples);

// Where the rows come from. With interaction_dir alone: exactly the dialog samples train_sed
// predict derives for that folder (annotator1.eaf's TurnTalk tier, annotator2.eaf's when the first
// has none; over the span of the folder's stream files). With eaf: that file's TurnTalk (and, for
// utterance-duration, Transcription) tiers, over the span of interaction_dir's stream files when it
// is given, else over the file's Interaction tier.
struct DialogCsvSource {
  std::string interaction_dir;
  std::string eaf;
  DialogFeatures dialog = DialogFeatures::kTurnElapsed;
  // interaction_dir alone, whose annotator files have no turn: no row (a header only: predict has
  // no DIALOG sample either) and a note, instead of an error. corpus synth, whose shortest
  // interactions may hold no turn.
  bool allow_no_turns = false;
};

struct DialogCsvRows {
  std::vector<Sample> samples;     // DIALOG samples, in time order
  std::string eaf;                 // the ELAN file they come from
  std::vector<std::string> notes;  // e.g. no Transcription tier under utterance-duration
  bool no_turns = false;           // allow_no_turns applied: no ELAN file with a turn
};

// REQUIRES: source.interaction_dir or source.eaf non-empty. An ELAN file without a TurnTalk tier,
// or one that is empty, is an error naming the file and what was expected; so is a folder whose
// annotator files have none (unless allow_no_turns).
StatusOr<DialogCsvRows> DeriveDialogCsv(const DialogCsvSource& source);

// DeriveDialogCsv, written atomically to `path` (sedmon/atomic_file.h); *rows (may be null) gets
// what was written.
Status WriteDialogCsv(const DialogCsvSource& source, const std::string& path,
                      DialogCsvRows* rows = nullptr);

}  // namespace sed
