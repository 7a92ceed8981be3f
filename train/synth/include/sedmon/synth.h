#pragma once
// The synthetic corpus: interactions shaped like UE-HRI (docs/synthetic.md). A latent engagement
// process (scenario phases, leaving early, SED segments with their causes) drives partial, noisy
// behavioural cues in the three sensor streams; two simulated annotators label it with realistic
// disagreement. Everything is a pure function of (options.seed, index): same seed, same bytes.
// Thread-safety: all functions are reentrant; WriteSynthCorpus runs its own worker threads.

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

struct SynthOptions {
  int interactions = 278;
  uint64_t seed = 1;
  int threads = 0;              // 0 = std::thread::hardware_concurrency()
  double duration_scale = 1.0;  // scales the scenario's length (< 1 for quick tests)
  // Scales every cue's strength in the sensor streams (0.2: weak cues, as in a small study whose
  // features barely carry the signal). The latent engagement and the annotations do not change:
  // the coders see the same people, the sensors see less of them. 1 writes today's bytes exactly.
  double cue_strength = 1.0;
  // The definition of the DIALOG values dialog.csv is written in (sedmon/dialog_csv.h): the one the
  // model that will read it was trained on (train_sed fit --dialog).
  DialogFeatures dialog = DialogFeatures::kTurnElapsed;
};

struct SynthSegment {
  double start = 0, end = 0;  // seconds on the interaction clock
  std::string value;
};

// Why a latent episode happens; the cues it shows depend on it.
enum class SynthCause : int { kBoredom = 0, kInterrupt, kRobotError, kPhone, kCount };

// Bits of SynthEpisode::cues.
namespace synth_cue {
enum : uint32_t {
  kGazeAversion = 1u << 0,  // looks away from the robot (gaze and partly the head)
  kHeadMotion = 1u << 1,    // head-motion bursts
  kStepBack = 1u << 2,      // moves away (distance, zone)
  kNoSmile = 1u << 3,       // smiles suppressed (AU06, AU12)
  kNegativeAu = 1u << 4,    // sadness / anger / disgust action units
  kPhoneLook = 1u << 5,     // looks down at a phone
  kOtherVoice = 1u << 6,    // another person talks (audio)
  kTurnAway = 1u << 7,      // turns the face out of the camera (OpenFace loses it)
};
}  // namespace synth_cue

// One latent behavioural episode: an SED (annotated), a confounder (the same cues, briefly, from
// an engaged user), a TBD or the final BD. Cues ramp in from `start - lead`, reach full strength at
// `start + rise` and fade out over `tail` after `end`.
struct SynthEpisode {
  enum Kind : int { kSed = 0, kConfounder, kTbd, kBd };
  Kind kind = kSed;
  SynthCause cause = SynthCause::kBoredom;
  double start = 0, end = 0, lead = 0, rise = 0.3, tail = 0;
  uint32_t cues = 0;
  float strength = 1;   // 0..1.5 overall intensity
  int emotion = 0;      // 0 sadness (AU01/04/15), 1 anger (AU04/05/07/23), 2 disgust (AU09/15)
  float direction = 1;  // +1 / -1: which side the user looks or turns to
};

struct SynthInteraction {
  std::string id;  // "u0001"
  int index = 0;
  uint64_t stream_seed = 0;  // seeds the sensor streams (WriteInteraction, GenerateSynthStreams)
  double duration = 0;       // recording length, seconds (every stream covers [0, duration])
  double interaction_start = 0;  // the latent Interaction segment
  double interaction_end = 0;
  bool multi_party = false;
  bool ends_single = false;  // multi-party that ends single-user (Interaction `Multi` then `Mono`)
  double multi_until = 0;    // when the others leave (== interaction_end unless ends_single)
  int leave_phase = 5;       // 0 agreement .. 4 survey; 5 = stayed to the end
  std::array<double, 6> phase_start{};  // phase k starts at phase_start[k]; [5] = scenario end
  double openface_fps = 30;
  float cue_scale =
      1;  // SynthOptions::cue_strength: multiplies each episode's strength in the streams

  std::vector<SynthSegment> truth_engagement;  // SED / EBD / TBD / BD, the latent truth
  std::array<std::vector<SynthSegment>, 2> annotators_engagement;
  std::array<std::vector<SynthSegment>, 2> annotators_interaction;  // Mono / Multi
  std::vector<SynthSegment> turns;                                  // Robot / User (TurnTalk)
  std::vector<SynthSegment> robot_gestures;  // the robot's head moves: face tracking lost
  std::vector<SynthEpisode> episodes;        // sorted by start - lead
  std::vector<SynthCause> sed_causes;        // cause of each SED/EBD of truth_engagement, in order

  // User baselines (differ per user).
  double base_distance = 1.0, base_lateral = 0, base_height = 0.3;
  double gaze_yaw0 = 0, gaze_pitch0 = 0, head_yaw0 = 0, head_pitch0 = 0, head_roll0 = 0;
  double smile_rate = 0.05, expressiveness = 1, head_mobility = 1, f0_user = 150, voice_level = 1;
  double ambient_noise = 0.1;
  std::array<float, 17> au_base{};
};

// Column names of the openface.csv columns after `frame, face_id, timestamp, confidence, success`.
extern const std::array<const char*, 17> kSynthAuNames;  // AU01 .. AU45 (the 17 intensities)

// One row of each stream, in the files' units (AU intensities 0..5, angles in radians).
struct SynthOpenFaceRow {
  int frame = 0;
  double t = 0;
  bool success = true;
  float confidence = 0.98f;
  float gaze_x = 0, gaze_y = 0;  // gaze_angle_x / _y
  float pose_t[3] = {0, 0, 0};   // pose_Tx/Ty/Tz (mm)
  float pose_r[3] = {0, 0, 0};   // pose_Rx (pitch), pose_Ry (yaw), pose_Rz (roll)
  std::array<float, 17> au_r{};
  std::array<uint8_t, 18> au_c{};  // AU01_c .. AU45_c incl. AU28_c
};
struct SynthOpenSmileRow {
  double t = 0;
  float voice_prob = 0, f0 = 0, loudness = 0, log_energy = 0;
  std::array<float, 12> mfcc{};
};
// Missing topics (no fresh value in this tick) are flagged in `missing` (bit i = value i of
// sonar, face_distance, head_x, head_y, head_z, engagement_zone, looking_at_robot).
struct SynthRobotRow {
  double t = 0;
  float sonar = 0, face_distance = 0, head[3] = {0, 0, 0};
  int zone = 0, looking = 0;
  uint32_t missing = 0;
};

// Receives the sensor streams of one interaction, each in time order (streams interleaved).
class SynthStreamSink {
 public:
  virtual ~SynthStreamSink() = default;
  virtual void OnOpenFace(const SynthOpenFaceRow& row) = 0;
  virtual void OnOpenSmile(const SynthOpenSmileRow& row) = 0;
  virtual void OnRobot(const SynthRobotRow& row) = 0;
};

// Stream rates.
constexpr double kSynthOpenSmileHz = 100;
constexpr double kSynthRobotHz = 10;

// The interaction `index` (0-based) of the corpus (options.seed, options.interactions): its
// scenario, latent engagement, annotations and user baselines. Cheap (no sensor samples).
// REQUIRES: 0 <= index < options.interactions.
SynthInteraction SimulateInteraction(const SynthOptions& options, int index);

// Generates the sensor streams of `interaction` into `sink`, deterministic in the interaction.
void GenerateSynthStreams(const SynthInteraction& interaction, SynthStreamSink* sink);

// Writes <dir>/openface.csv, opensmile.csv, robot.csv, annotator1.eaf, annotator2.eaf (each to a
// temporary name, then renamed), then dialog.csv: the DIALOG stream a robot would have streamed,
// derived from those files by the corpus reader's own derivation (sedmon/dialog_csv.h) in
// definition `dialog`. `dir` must exist. On success adds the bytes written to *bytes.
// *no_turns (may be null) is set when dialog.csv holds the header only (no turn to derive from).
Status WriteInteraction(const SynthInteraction& interaction, const std::string& dir,
                        uint64_t* bytes = nullptr,
                        DialogFeatures dialog = DialogFeatures::kTurnElapsed,
                        bool* no_turns = nullptr);

// The ELAN file of annotator `annotator` (0 or 1) as text (EAF 3.0).
std::string SynthEafText(const SynthInteraction& interaction, int annotator);

struct SynthCorpusSummary {
  int interactions = 0, single_user = 0, multi_party = 0, multi_ending_single = 0;
  double hours = 0;
  int sed_segments = 0;  // truth SED + EBD
  uint64_t bytes = 0;
  double seconds = 0;
  // Interactions without a TurnTalk turn (the shortest ones at a small --duration-scale): their
  // dialog.csv holds the header only, as predict has no DIALOG sample there.
  int without_turns = 0;
};

// Writes the corpus into out_dir/<id>/ (created), interactions in parallel. `progress` (may be
// empty) is called with the number of finished interactions, serialised, from worker threads.
Status WriteSynthCorpus(const SynthOptions& options, const std::string& out_dir,
                        const std::function<void(int done, int total)>& progress,
                        SynthCorpusSummary* summary = nullptr);

}  // namespace sed
