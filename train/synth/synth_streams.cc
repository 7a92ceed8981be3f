// The sensor side of the synthetic corpus: the latent episodes of a SynthInteraction become cue
// envelopes on a 20 Hz grid (with the user's slow drifts, smiles, nods and head jitter), which are
// then sampled at each stream's native rate with per-sample noise and missing values.
#include <algorithm>
#include <cmath>
#include <vector>

#include "sedmon/synth.h"
#include "synth_random.h"

namespace sed {

using synth_internal::MixSeed;
using synth_internal::SynthRng;

namespace {

constexpr double kGridDt = 0.05;

// Channels of the grid.
enum Channel : int {
  kGazeYaw = 0,  // signed aversion of the gaze (rad)
  kGazePitch,    // downward gaze (rad)
  kHeadYawOff,   // signed turn of the head (rad)
  kHeadPitchOff,
  kHeadJitYaw,  // head-motion bursts (rad)
  kHeadJitPitch,
  kHeadJitRoll,
  kDistance,  // metres from the robot
  kLateral,
  kSmile,     // AU06/AU12 intensity added (0..5)
  kNeg0,      // sadness level 0..1.5
  kNeg1,      // anger
  kNeg2,      // disgust
  kTurnAway,  // 0..1.5: the face is out of the camera
  kAway,      // 0..1: the user is gone (TBD, BD, before/after the interaction)
  kOther,     // another person's voice 0..1
  kLowVoice,  // 0..1: speaks less loud
  kGazeDriftYaw,
  kGazeDriftPitch,
  kChannels
};

bool InSegments(const std::vector<SynthSegment>& segs, size_t* cursor, double t) {
  while (*cursor < segs.size() && segs[*cursor].end <= t) ++*cursor;
  return *cursor < segs.size() && segs[*cursor].start <= t;
}

double Smooth(double u) {
  u = std::min(1.0, std::max(0.0, u));
  return u * u * (3 - 2 * u);
}

// Envelope of an episode at time t: starts a little before the annotated start, grows to full
// strength over the first seconds, holds, then fades after the end: the evidence about a moment
// keeps arriving for a few seconds after it.
double Envelope(const SynthEpisode& e, double t) {
  if (t < e.start - e.lead || t > e.end + e.tail) return 0;
  const double full = std::min(e.end, e.start + e.rise);
  if (t < full) return Smooth((t - (e.start - e.lead)) / std::max(0.05, full - (e.start - e.lead)));
  if (t <= e.end) return 1;
  return 1 - Smooth((t - e.end) / std::max(0.05, e.tail));
}

class Grid {
 public:
  Grid(const SynthInteraction& x) : x_(x), n_(static_cast<int>(x.duration / kGridDt) + 3) {
    data_.assign(static_cast<size_t>(n_) * kChannels, 0.f);
    SynthRng rng(MixSeed(x.stream_seed, 11, 0));
    Episodes(&rng);
    Processes(&rng);
  }

  // Channel c at time t, linearly interpolated.
  float At(double t, int c) const {
    double f = t / kGridDt;
    int i = static_cast<int>(f);
    if (i < 0) i = 0, f = 0;
    if (i >= n_ - 1) i = n_ - 2, f = i + 1;
    const double w = f - i;
    return static_cast<float>((1 - w) * V(i, c) + w * V(i + 1, c));
  }
  // Reads every channel at t.
  void Sample(double t, float* out) const {
    double f = t / kGridDt;
    int i = std::min(std::max(0, static_cast<int>(f)), n_ - 2);
    const float w = static_cast<float>(std::min(1.0, std::max(0.0, f - i)));
    const float* a = &data_[static_cast<size_t>(i) * kChannels];
    const float* b = a + kChannels;
    for (int c = 0; c < kChannels; ++c) out[c] = a[c] + w * (b[c] - a[c]);
  }

 private:
  float& V(int i, int c) { return data_[static_cast<size_t>(i) * kChannels + c]; }
  float V(int i, int c) const { return data_[static_cast<size_t>(i) * kChannels + c]; }

  void Episodes(SynthRng* rng) {
    step_.assign(n_, 0.f);
    hm_.assign(n_, 0.f);
    nosmile_.assign(n_, 0.f);
    for (const auto& e : x_.episodes) {
      const int i0 = std::max(0, static_cast<int>((e.start - e.lead) / kGridDt));
      const int i1 = std::min(n_ - 1, static_cast<int>((e.end + e.tail) / kGridDt) + 1);
      // --cue-strength scales what the sensors see of the episode, not the episode itself.
      const float s = e.strength * x_.cue_scale;
      const float aversion = static_cast<float>(rng->Uniform(0.25, 0.6));
      const float step = static_cast<float>(rng->Uniform(0.25, 0.9));
      // Gaze aversion comes and goes: away for 1-4 s, back to the robot for 0.3-1.5 s.
      bool away = true;
      double toggle = e.start - e.lead + rng->Uniform(1.0, 4.0);
      // Head-motion bursts: a strong one at the onset, then a few more.
      std::vector<std::pair<double, double>> bursts = {
          {e.start - e.lead, e.start + rng->Uniform(0.5, 2.0)}};
      for (double t = e.start + rng->Exponential(3.0); t < e.end; t += rng->Exponential(3.0))
        bursts.push_back({t, t + rng->Uniform(0.5, 1.5)});
      size_t bc = 0;
      for (int i = i0; i <= i1; ++i) {
        const double t = i * kGridDt;
        const float env = static_cast<float>(Envelope(e, t));
        if (env <= 0) continue;
        while (t > toggle) {
          away = !away;
          toggle += away ? rng->Uniform(1.0, 4.0) : rng->Uniform(0.3, 1.5);
        }
        const float g = env * s * (away ? 1.f : 0.15f);
        if (e.cues & synth_cue::kGazeAversion) {
          V(i, kGazeYaw) += e.direction * aversion * g;
          V(i, kGazePitch) += 0.1f * g;
          V(i, kHeadYawOff) += e.direction * 0.45f * aversion * g;
        }
        if (e.cues & synth_cue::kPhoneLook) {
          V(i, kGazePitch) += 0.45f * env * s;
          V(i, kHeadPitchOff) += 0.3f * env * s;
        }
        if (e.cues & synth_cue::kTurnAway) {
          V(i, kTurnAway) += env * s * (away ? 1.f : 0.3f);
          V(i, kHeadYawOff) += e.direction * 0.7f * env * std::min(1.f, s) * (away ? 1.f : 0.3f);
        }
        if (e.cues & synth_cue::kHeadMotion) {
          while (bc < bursts.size() && bursts[bc].second < t) ++bc;
          const bool burst = bc < bursts.size() && bursts[bc].first <= t;
          hm_[i] += env * s * (burst ? 1.f : 0.3f);
        }
        if (e.cues & synth_cue::kStepBack) step_[i] += step * env * s;
        if (e.cues & synth_cue::kNoSmile)
          nosmile_[i] = std::max(nosmile_[i], std::min(1.f, env * s * 1.2f));
        if (e.cues & synth_cue::kNegativeAu) V(i, kNeg0 + e.emotion) += env * s;
        if (e.cues & synth_cue::kOtherVoice)
          V(i, kOther) = std::max(V(i, kOther), env * x_.cue_scale);
        if (e.kind == SynthEpisode::kSed)
          V(i, kLowVoice) = std::max(V(i, kLowVoice), env * std::min(1.f, s));
        if (e.kind == SynthEpisode::kTbd) V(i, kAway) = std::max(V(i, kAway), env);
        if (e.kind == SynthEpisode::kBd) {
          const double u = (t - e.start) / std::max(0.5, e.end - e.start);
          V(i, kAway) = std::max(V(i, kAway), static_cast<float>(Smooth(u)));
        }
      }
    }
    // Not there before the interaction, gone after it.
    for (int i = 0; i < n_; ++i) {
      const double t = i * kGridDt;
      float a = 0;
      if (t < x_.interaction_start) a = static_cast<float>(1 - Smooth(t / x_.interaction_start));
      if (t > x_.interaction_end - 0.5)
        a = std::max(a, static_cast<float>(Smooth((t - x_.interaction_end + 0.5) / 2.0)));
      if (x_.leave_phase < 5 && t > x_.interaction_end) a = 1;
      V(i, kAway) = std::max(V(i, kAway), a);
    }
  }

  void Processes(SynthRng* rng) {
    auto ar = [&](double tau) { return static_cast<float>(std::exp(-kGridDt / tau)); };
    const float a_slow = ar(15.0), a_gaze = ar(1.5), a_head = ar(3.0), a_jit = ar(0.2),
                a_step = ar(1.2);
    auto inov = [](float a, float sd) { return sd * std::sqrt(1 - a * a); };
    float dist = 0, lat = 0, gdy = 0, gdp = 0, hy = 0, hp = 0, hr = 0, jy = 0, jp = 0, jr = 0;
    float step = 0, smile = 0, smile_target = 0, nod_phase = 0;
    double smile_until = -1, nod_until = -1;
    size_t robot_cursor = 0;
    std::vector<SynthSegment> robot_turns;
    for (const auto& s : x_.turns)
      if (s.value == "Robot") robot_turns.push_back(s);
    const float mob = static_cast<float>(x_.head_mobility);
    for (int i = 0; i < n_; ++i) {
      const double t = i * kGridDt;
      const bool robot_speaks = InSegments(robot_turns, &robot_cursor, t);
      dist = a_slow * dist + inov(a_slow, 0.07f) * rng->FastNormal();
      lat = a_slow * lat + inov(a_slow, 0.06f) * rng->FastNormal();
      gdy = a_gaze * gdy + inov(a_gaze, 0.09f) * rng->FastNormal();
      gdp = a_gaze * gdp + inov(a_gaze, 0.06f) * rng->FastNormal();
      hy = a_head * hy + inov(a_head, 0.08f * mob) * rng->FastNormal();
      hp = a_head * hp + inov(a_head, 0.05f * mob) * rng->FastNormal();
      hr = a_head * hr + inov(a_head, 0.04f * mob) * rng->FastNormal();
      const float level = 0.02f + 0.2f * std::min(1.5f, hm_[i]);
      jy = a_jit * jy + inov(a_jit, level * mob) * rng->FastNormal();
      jp = a_jit * jp + inov(a_jit, 0.8f * level * mob) * rng->FastNormal();
      jr = a_jit * jr + inov(a_jit, 0.5f * level * mob) * rng->FastNormal();
      step = a_step * step + (1 - a_step) * step_[i];
      // Smiles: less often when the user disengages, more in the lively and funny phases.
      const int phase = t >= x_.phase_start[3] && t < x_.phase_start[4]
                            ? 3
                            : (t >= x_.phase_start[1] && t < x_.phase_start[2] ? 1 : 2);
      double rate = x_.smile_rate * (phase == 2 ? 1.0 : 1.8) * (robot_speaks ? 1.3 : 1.0);
      rate *= 1.0 - 0.85 * nosmile_[i];
      if (t > smile_until && rng->Bernoulli(rate * kGridDt)) {
        smile_until = t + rng->Uniform(1.0, 4.0);
        smile_target = static_cast<float>(rng->Uniform(0.8, 3.2) * x_.expressiveness);
      }
      const float target = t < smile_until ? smile_target * (1 - 0.8f * nosmile_[i]) : 0.f;
      smile += 0.25f * (target - smile);
      // Engaged listeners nod while the robot speaks: head motion that is not disengagement.
      if (robot_speaks && t > nod_until && hm_[i] < 0.2f && rng->Bernoulli(0.12 * kGridDt * 5))
        nod_until = t + rng->Uniform(0.5, 1.2);
      nod_phase += static_cast<float>(2 * M_PI * 2.5 * kGridDt);
      const float nod = t < nod_until ? 0.07f * std::sin(nod_phase) : 0.f;

      V(i, kDistance) = static_cast<float>(x_.base_distance) + dist + step + 2.6f * V(i, kAway);
      V(i, kLateral) = static_cast<float>(x_.base_lateral) + lat;
      V(i, kSmile) = smile;
      V(i, kHeadYawOff) += hy;
      V(i, kHeadPitchOff) += hp + nod;
      V(i, kHeadJitYaw) = jy;
      V(i, kHeadJitPitch) = jp;
      V(i, kHeadJitRoll) = jr + hr;
      V(i, kGazeDriftYaw) = gdy;
      V(i, kGazeDriftPitch) = gdp;
    }
  }

  const SynthInteraction& x_;
  int n_;
  std::vector<float> data_;
  std::vector<float> step_, hm_, nosmile_;
};

// Action units' responses (added to the intensity, 0..5 scale) to sadness, anger, disgust.
// Order of kSynthAuNames: 01 02 04 05 06 07 09 10 12 14 15 17 20 23 25 26 45.
constexpr float kEmotionAu[3][17] = {
    {1.4f, 0.2f, 1.1f, 0, 0, 0, 0, 0, 0, 0, 1.2f, 0.4f, 0, 0, 0, 0, 0},     // sadness
    {0, 0, 1.3f, 1.0f, 0, 1.3f, 0, 0.2f, 0, 0, 0, 0.3f, 0, 1.1f, 0, 0, 0},  // anger
    {0, 0, 0.3f, 0, 0, 0.4f, 1.4f, 0.8f, 0, 0, 0.9f, 0.3f, 0, 0, 0, 0, 0},  // disgust
};

class Streams {
 public:
  Streams(const SynthInteraction& x, SynthStreamSink* sink) : x_(x), sink_(sink), grid_(x) {
    for (const auto& s : x.turns) (s.value == "Robot" ? robot_turns_ : user_turns_).push_back(s);
  }

  void Run() {
    const double fps = x_.openface_fps;
    const int n_face = static_cast<int>(x_.duration * fps) + 1;
    const int n_smile = static_cast<int>(x_.duration * kSynthOpenSmileHz) + 1;
    const int n_robot = static_cast<int>(x_.duration * kSynthRobotHz) + 1;
    SynthRng face_rng(MixSeed(x_.stream_seed, 12, 0));
    SynthRng smile_rng(MixSeed(x_.stream_seed, 13, 0));
    SynthRng robot_rng(MixSeed(x_.stream_seed, 14, 0));
    Voices(&smile_rng);
    int f = 0, s = 0, r = 0;
    double robot_next = 0;
    while (f < n_face || s < n_smile || r < n_robot) {
      const double tf = f < n_face ? f / fps : 1e30;
      const double ts = s < n_smile ? s / kSynthOpenSmileHz : 1e30;
      const double tr = r < n_robot ? robot_next : 1e30;
      if (tf <= ts && tf <= tr) {
        Face(f, tf, &face_rng);
        ++f;
      } else if (ts <= tr) {
        Smile(ts, &smile_rng);
        ++s;
      } else {
        Robot(tr, &robot_rng);
        ++r;
        robot_next = r / kSynthRobotHz + robot_rng.Uniform(-0.02, 0.02);
      }
    }
  }

 private:
  void Face(int frame, double t, SynthRng* rng) {
    float g[kChannels];
    grid_.Sample(t, g);
    SynthOpenFaceRow row;
    row.frame = frame + 1;
    row.t = t;
    const bool gesture = InSegments(x_.robot_gestures, &gesture_cursor_, t);
    const bool talking = InSegments(user_turns_, &face_user_cursor_, t);
    const double head_yaw = x_.head_yaw0 + g[kHeadYawOff] + g[kHeadJitYaw];
    bool ok = g[kAway] < 0.4f && std::fabs(head_yaw) < 0.85;
    if (ok && gesture && rng->Bernoulli(0.85)) ok = false;
    if (ok && g[kTurnAway] > 0.55f && rng->Bernoulli(std::min(0.95, 0.6 + 0.3 * g[kTurnAway])))
      ok = false;
    if (ok && rng->Bernoulli(0.015)) ok = false;
    if (blink_ > 0)
      --blink_;
    else if (rng->Bernoulli(0.3 / x_.openface_fps))
      blink_ = std::max(2, static_cast<int>(0.2 * x_.openface_fps));
    if (!ok) {
      row.success = false;
      row.confidence = static_cast<float>(rng->Uniform(0.0, 0.3));
      sink_->OnOpenFace(row);
      return;
    }
    row.confidence = static_cast<float>(std::min(0.98, 0.9 + 0.03 * rng->FastNormal()));
    row.gaze_x = static_cast<float>(x_.gaze_yaw0) + g[kGazeDriftYaw] + g[kGazeYaw] +
                 0.35f * g[kHeadJitYaw] + 0.03f * rng->FastNormal();
    row.gaze_y = static_cast<float>(x_.gaze_pitch0) + g[kGazeDriftPitch] + g[kGazePitch] +
                 0.3f * g[kHeadJitPitch] + 0.03f * rng->FastNormal();
    row.pose_r[0] = static_cast<float>(x_.head_pitch0) + g[kHeadPitchOff] + g[kHeadJitPitch] +
                    0.01f * rng->FastNormal();
    row.pose_r[1] = static_cast<float>(head_yaw) + 0.01f * rng->FastNormal();
    row.pose_r[2] = static_cast<float>(x_.head_roll0) + g[kHeadJitRoll] + 0.01f * rng->FastNormal();
    row.pose_t[0] = 1000 * g[kLateral] + 5 * rng->FastNormal();
    row.pose_t[1] = static_cast<float>(-1000 * (x_.base_height - 0.3)) + 5 * rng->FastNormal();
    row.pose_t[2] = 1000 * g[kDistance] + 10 * rng->FastNormal();
    const float e = static_cast<float>(x_.expressiveness);
    const float mouth =
        talking ? 0.6f + 0.6f * std::fabs(std::sin(static_cast<float>(t * 2 * M_PI * 2.7))) : 0.f;
    for (int k = 0; k < 17; ++k) {
      float v = x_.au_base[k] * e + 0.18f * rng->FastNormal();
      for (int em = 0; em < 3; ++em) v += kEmotionAu[em][k] * g[kNeg0 + em] * e;
      v = std::max(0.f, std::min(5.f, v));
      row.au_r[k] = v;
    }
    auto add = [&](int k, float d) { row.au_r[k] = std::max(0.f, std::min(5.f, row.au_r[k] + d)); };
    add(4, 0.8f * g[kSmile]);                                             // AU06
    add(8, 1.0f * g[kSmile]);                                             // AU12
    add(14, 0.25f * g[kSmile] + 1.3f * mouth);                            // AU25
    add(15, 0.9f * mouth);                                                // AU26
    if (blink_ > 0) add(16, static_cast<float>(rng->Uniform(2.0, 4.0)));  // AU45
    static const int kCOf[18] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, -1, 16};
    for (int k = 0; k < 18; ++k) {
      const float v = kCOf[k] < 0 ? 0.2f * rng->Uniform() * 5 : row.au_r[kCOf[k]];
      row.au_c[k] = v + 0.3f * rng->FastNormal() > 1.0f ? 1 : 0;
    }
    sink_->OnOpenFace(row);
  }

  void Voices(SynthRng* rng) {
    for (auto& m : mfcc_mean_)
      for (int k = 0; k < 12; ++k)
        m[k] = static_cast<float>(rng->Normal(k == 0 ? 0.0 : -2.0 / (k + 1), k < 3 ? 9.0 : 4.0));
    other_f0_ = rng->Uniform(100, 240);
  }

  void Smile(double t, SynthRng* rng) {
    float g[kChannels];
    grid_.Sample(t, g);
    const bool robot = InSegments(robot_turns_, &smile_robot_cursor_, t);
    const bool user = InSegments(user_turns_, &smile_user_cursor_, t);
    const bool other = g[kOther] > 0.3f;
    const int src = robot ? 1 : user ? 2 : other ? 3 : 0;  // 0 silence
    if (src != src_) {
      src_ = src;
      voiced_ = false;
      run_ = 0;
    }
    if (--run_ <= 0) {
      voiced_ = !voiced_;
      run_ = voiced_ ? 8 + rng->Int(18) : 3 + rng->Int(8);
    }
    f0_drift_ = 0.97f * f0_drift_ + 0.02f * rng->FastNormal();
    SynthOpenSmileRow row;
    row.t = t;
    const float dist = std::max(0.4f, g[kDistance]);
    float level = static_cast<float>(x_.ambient_noise);
    double f0 = 0;
    switch (src) {
      case 1:
        level += 0.9f;
        f0 = 195;
        break;
      case 2:
        level += static_cast<float>(x_.voice_level) * 0.8f / std::pow(dist, 0.7f) *
                 (1 - 0.3f * g[kLowVoice]);
        f0 = x_.f0_user;
        break;
      case 3:
        level += 0.45f * g[kOther];
        f0 = other_f0_;
        break;
      default:
        break;
    }
    const bool voiced = src != 0 && voiced_;
    level *= 1 + 0.15f * rng->FastNormal();
    level = std::max(0.005f, level * (voiced || src == 0 ? 1.f : 0.5f));
    row.loudness = level;
    row.voice_prob =
        std::max(0.f, std::min(1.f, (voiced ? 0.82f : 0.3f) + 0.08f * rng->FastNormal()));
    row.f0 = voiced ? static_cast<float>(f0 * (1 + f0_drift_ + 0.02 * rng->FastNormal())) : 0.f;
    row.log_energy = std::log(0.02f * level * level + 1e-6f) + 0.2f * rng->FastNormal();
    const auto& m = mfcc_mean_[src];
    for (int k = 0; k < 12; ++k) {
      mfcc_state_[k] = 0.6f * mfcc_state_[k] + 0.8f * rng->FastNormal();
      row.mfcc[k] =
          m[k] * (voiced || src == 0 ? 1.f : 0.6f) + (k < 3 ? 4.f : 2.5f) * mfcc_state_[k];
    }
    sink_->OnOpenSmile(row);
  }

  void Robot(double t, SynthRng* rng) {
    float g[kChannels];
    grid_.Sample(std::max(0.0, t), g);
    SynthRobotRow row;
    row.t = std::max(0.0, t);
    const bool gesture = InSegments(x_.robot_gestures, &robot_gesture_cursor_, row.t);
    const bool present = g[kAway] < 0.7f;
    row.sonar = present ? g[kDistance] - 0.12f + 0.03f * rng->FastNormal()
                        : static_cast<float>(rng->Uniform(3.0, 5.0));
    if (x_.multi_party && row.t < x_.multi_until && rng->Bernoulli(0.05))
      row.sonar = std::min(row.sonar, static_cast<float>(rng->Uniform(0.6, 1.8)));  // someone else
    const double head_yaw = x_.head_yaw0 + g[kHeadYawOff] + g[kHeadJitYaw];
    bool face = present && g[kTurnAway] < 0.6f && std::fabs(head_yaw) < 1.0;
    if (face && gesture && rng->Bernoulli(0.3)) face = false;
    if (face && rng->Bernoulli(0.04)) face = false;
    const float fd = g[kDistance] + 0.04f * rng->FastNormal();
    row.face_distance = fd;
    row.head[0] = fd * 0.98f;
    row.head[1] = g[kLateral] + 0.02f * rng->FastNormal();
    row.head[2] = static_cast<float>(x_.base_height) + 0.02f * rng->FastNormal();
    const float d = face ? fd : row.sonar + 0.12f;
    row.zone = !present && !face ? 0 : d < 1.5f ? 1 : d < 2.5f ? 2 : 3;
    const double gaze = std::fabs(x_.gaze_yaw0 + g[kGazeYaw] + g[kGazeDriftYaw] + 0.5 * head_yaw);
    const double pitch = std::fabs(g[kGazePitch] + 0.5 * g[kHeadPitchOff]);
    row.looking = gaze < 0.3 && pitch < 0.3 ? 1 : 0;
    if (rng->Bernoulli(0.06)) row.looking = 1 - row.looking;
    if (!face) row.missing |= 0x5e;  // face_distance, head x/y/z, looking (bits 1-4, 6)
    for (int k = 0; k < 7; ++k)
      if (rng->Bernoulli(0.03)) row.missing |= 1u << k;  // no fresh value in this tick
    sink_->OnRobot(row);
  }

  const SynthInteraction& x_;
  SynthStreamSink* sink_;
  Grid grid_;
  std::vector<SynthSegment> robot_turns_, user_turns_;
  size_t gesture_cursor_ = 0, face_user_cursor_ = 0, smile_robot_cursor_ = 0,
         smile_user_cursor_ = 0, robot_gesture_cursor_ = 0;
  int blink_ = 0;
  // openSMILE state.
  int src_ = -1, run_ = 0;
  bool voiced_ = false;
  float f0_drift_ = 0;
  double other_f0_ = 150;
  std::array<std::array<float, 12>, 4> mfcc_mean_{};
  std::array<float, 12> mfcc_state_{};
};

}  // namespace

void GenerateSynthStreams(const SynthInteraction& interaction, SynthStreamSink* sink) {
  Streams(interaction, sink).Run();
}

}  // namespace sed
