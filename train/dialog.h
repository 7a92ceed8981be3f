#pragma once
// The dialog stream offline: the robot-speaking flag and the robot / user speech durations derived
// from an annotator's TurnTalk tier, sampled at kDialogRateHz on the interaction clock. Online the
// robot computes the same three values from its TTS / ASR events and sends them as stream DIALOG.
// Values are causal (known at time t): robot_speaking is 1 inside a `Robot` turn; the durations are
// the seconds elapsed since the start of the current Robot (resp. User) turn, 0 outside one.
// Thread-safety: pure function.

#include <vector>

#include "infer/features.h"
#include "train/labels.h"

namespace sed {

constexpr double kDialogRateHz = 10.0;

// Dialog samples at k / kDialogRateHz for every k with begin <= t < end.
std::vector<Sample> DialogSamples(const std::vector<Segment>& turns, double begin, double end);

}  // namespace sed
