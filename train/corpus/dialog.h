#pragma once
// The dialog stream offline: the robot-speaking flag and the robot / user speech durations derived
// from an annotator's TurnTalk tier (and Transcription tier), on the interaction clock. Online the
// robot computes the same three values from its TTS / ASR events and sends them as stream DIALOG.
// Two definitions (DialogFeatures, infer/features/include/sedmon/features.h):
//   - turn-elapsed (sedmon's): a sample at every k / kDialogRateHz; robot_speaking is 1 inside a
//     `Robot` turn; the durations are the seconds since the current Robot (resp. User) turn began,
//     0 outside one. Causal: known at time t.
//   - utterance-duration (the authors' preprocessing): one sample per 500 ms block, at its start
//     b * kBlockSeconds, when that instant is inside an utterance (a Transcription annotation,
//     whose speaker is the TurnTalk turn holding its start; with no Transcription tier the TurnTalk
//     turns themselves). robot_speaking is 1 for a Robot utterance, 0 for a User one; the speaker's
//     duration is the utterance's whole length, the other's 0. No sample outside an utterance: the
//     block's dialog values are missing (imputed like any missing value).
// Thread-safety: pure functions.

#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/labels.h"

namespace sed {

constexpr double kDialogRateHz = 10.0;

// Dialog samples with begin <= t < end. `utterances` (Transcription) is used by utterance-duration
// only; empty means "the turns are the utterances".
std::vector<Sample> DialogSamples(DialogFeatures definition, const std::vector<Segment>& turns,
                                  const std::vector<Segment>& utterances, double begin, double end);

// The span an interaction's dialog samples are derived over, [*begin, *end): from the first of
// `others` (the other streams' samples) to just past the last, or the `interaction` tier's extent
// when there is none ([0, 1e-9) when neither). What LoadInteractionSamples, hence `train_sed
// predict`, uses, and what dialog.csv covers (sedmon/dialog_csv.h).
void DialogSpan(const std::vector<Sample>& others, const std::vector<Segment>& interaction,
                double* begin, double* end);

}  // namespace sed
