// The latent side of the synthetic corpus: corpus plan (party type, leave phase), scenario phases,
// robot/user turns, the engagement episodes (SED, EBD, TBD, BD, confounders) and two annotators.
#include "sedmon/synth.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "synth_random.h"

namespace sed {

using synth_internal::MixSeed;
using synth_internal::SynthRng;

const std::array<const char*, 17> kSynthAuNames = {"AU01", "AU02", "AU04", "AU05", "AU06", "AU07",
                                                   "AU09", "AU10", "AU12", "AU14", "AU15", "AU17",
                                                   "AU20", "AU23", "AU25", "AU26", "AU45"};

namespace {

// UE-HRI's counts (UE-HRI.md): party type and the phase users left in, out of 278.
constexpr int kPartyCounts[3] = {209, 37, 32};           // single, multi, multi then single
constexpr int kLeaveCounts[6] = {0, 72, 84, 70, 6, 46};  // agreement .. survey, stayed
// Share of the scenario's length taken by each phase: agreement, welcome, dialog, cucumber, survey.
constexpr double kPhaseShare[5] = {0.06, 0.14, 0.40, 0.22, 0.18};
constexpr double kScenarioMeanS = 14.0 * 60, kScenarioSdS = 5.0 * 60, kScenarioMinS = 4 * 60;

constexpr double kSedMeanS = 6.8, kSedSdS = 10, kLastSedMeanS = 10, kLastSedSdS = 16;
constexpr double kSedMinS = 1.0, kSedMaxS = 60;
constexpr double kSedPerSecond = 3.0 / 420.0;  // background SED rate (boredom, phone)

// The annotators (Builder::Annotate), docs/synthetic.md section 5. An SED of d seconds is missed
// with p = floor + short * faintness * exp(-(d - 1 s) / scale) (faintness 0-2, mean 1; EBD apart);
// its onset and offset move by Normal(bias, sd + rel * d). A confounder is marked with p = false
// alarm * (strength / 0.75) * min(1, length / 2 s). Two marks an engaged gap g apart become one
// with p = exp(-g / scale). A segment longer than kAnnotSplitMinS is split with p = kAnnotSplit.
constexpr double kAnnotMissFloor = 0.03, kAnnotMissShort = 0.35, kAnnotMissScaleS = 2.0;
constexpr double kAnnotMissEbd = 0.03;
constexpr double kAnnotOnsetSdS = 0.5, kAnnotOnsetSdRel = 0.04;
constexpr double kAnnotOffsetSdS = 0.7, kAnnotOffsetSdRel = 0.07;
constexpr double kAnnotFalseAlarm = 0.04, kAnnotRandomEveryS = 30 * 60;
constexpr double kAnnotLumpScaleS = 2.5;
constexpr double kAnnotSplitMinS = 6.0, kAnnotSplit = 0.15;

// Counts of `n` items split like `counts` (largest remainder), expanded to a list of classes.
std::vector<int> Apportion(const int* counts, int classes, int n) {
  int total = 0;
  for (int c = 0; c < classes; ++c) total += counts[c];
  std::vector<int> got(classes);
  std::vector<std::pair<double, int>> rema;
  int used = 0;
  for (int c = 0; c < classes; ++c) {
    const double exact = static_cast<double>(counts[c]) * n / total;
    got[c] = static_cast<int>(exact);
    used += got[c];
    rema.push_back({-(exact - got[c]), c});
  }
  std::stable_sort(rema.begin(), rema.end());
  for (int i = 0; used < n; ++i, ++used) ++got[rema[i % classes].second];
  std::vector<int> out;
  for (int c = 0; c < classes; ++c) out.insert(out.end(), got[c], c);
  return out;
}

void Shuffle(std::vector<int>* v, SynthRng* rng) {
  for (int i = static_cast<int>(v->size()) - 1; i > 0; --i)
    std::swap((*v)[i], (*v)[rng->Int(i + 1)]);
}

bool Inside(const std::vector<SynthSegment>& segs, double t) {
  for (const auto& s : segs)
    if (t >= s.start && t < s.end) return true;
  return false;
}

double Clamp(double v, double lo, double hi) { return std::min(hi, std::max(lo, v)); }

struct Builder {
  Builder(SynthInteraction& xi, uint64_t seed) : x(xi), rng(seed) {}
  SynthInteraction& x;
  SynthRng rng;
  std::vector<double> long_pauses;  // robot errors: start of a long pause in the dialog
  double end_of_turns = 0;          // when the user stops being in the scenario (leave or end)

  int PhaseAt(double t) const {
    for (int k = 4; k >= 0; --k)
      if (t >= x.phase_start[k]) return k;
    return 0;
  }

  void Turns() {
    double t = x.interaction_start + rng.Uniform(0.5, 2.0);
    auto add = [&](double a, double b, const char* who) {
      b = std::min(b, end_of_turns);
      if (b - a >= 0.2) x.turns.push_back({a, b, who});
    };
    while (t < end_of_turns - 1) {
      const int phase = PhaseAt(t);
      double robot = 0, user = 0, gap1 = rng.Uniform(0.3, 1.0), gap2 = rng.Uniform(0.4, 1.4);
      double p_user = 1;
      switch (phase) {
        case 0:
          robot = rng.Uniform(3, 6);
          user = rng.Uniform(0.5, 1.5);
          p_user = 0.3;
          gap2 = rng.Uniform(4, 12);
          break;  // reading and signing the form on the tablet
        case 1:
          robot = rng.Uniform(4, 10);
          user = rng.Uniform(0.5, 2.0);
          p_user = 0.35;
          break;
        case 2:
          robot = rng.Uniform(2, 6);
          user = rng.LogNormal(3.5, 2.5);
          p_user = 0.95;
          break;
        case 3:
          robot = rng.Uniform(4, 10);
          user = rng.Uniform(0.5, 2.5);
          p_user = 0.4;
          break;
        default:
          robot = rng.Uniform(2, 4);
          user = rng.Uniform(0.5, 1.5);
          p_user = 0.9;
          break;
      }
      add(t, t + robot, "Robot");
      // The robot's lively animations move its head (and camera) during many of its turns.
      const double p_gesture = phase == 1 ? 0.85 : (phase == 3 ? 0.6 : 0.35);
      if (rng.Bernoulli(p_gesture) && robot > 1.5) {
        const double g0 = t + rng.Uniform(0, robot - 1.0);
        x.robot_gestures.push_back({g0, std::min(t + robot, g0 + rng.Uniform(0.6, 2.5)), "head"});
      }
      t += robot + gap1;
      if ((phase == 2 || phase == 4) && rng.Bernoulli(0.07)) {
        // A robot error: it misses the answer and stays silent for a long while.
        if (rng.Bernoulli(0.5)) {
          add(t, t + user, "User");
          t += user;
        }
        long_pauses.push_back(t);
        t += rng.Uniform(4, 12);
        continue;
      }
      if (rng.Bernoulli(p_user)) {
        add(t, t + user, "User");
        t += user + gap2;
      } else {
        t += gap2 * 0.5;
      }
    }
  }

  double SedDuration(bool last) {
    const double d =
        last ? rng.LogNormal(kLastSedMeanS, kLastSedSdS) : rng.LogNormal(kSedMeanS, kSedSdS);
    return Clamp(d, kSedMinS, last ? 1.5 * kSedMaxS : kSedMaxS);
  }

  bool Free(double a, double b, double margin) const {
    for (const auto& e : x.episodes)
      if (e.kind != SynthEpisode::kConfounder && a < e.end + margin && b > e.start - margin)
        return false;
    return true;
  }

  uint32_t PickCues(SynthCause cause, bool ebd) {
    // Probability of each cue per cause: gaze, head, step, nosmile, negau, phone, voice, turnaway.
    static const double kP[4][8] = {
        {0.55, 0.5, 0.3, 0.65, 0.4, 0, 0, 0.12},   // boredom
        {0.75, 0.55, 0.15, 0.45, 0.2, 0, 1, 0.3},  // interrupt
        {0.45, 0.5, 0.25, 0.55, 0.55, 0, 0, 0.1},  // robot error
        {0.2, 0.3, 0.1, 0.5, 0.15, 1, 0, 0.15},    // phone
    };
    const int c = static_cast<int>(cause);
    uint32_t cues = 0;
    for (int tries = 0; cues == 0 && tries < 10; ++tries)
      for (int i = 0; i < 8; ++i) {
        double p = kP[c][i];
        if (ebd && i == 2) p = 0.75;
        if (rng.Bernoulli(p)) cues |= 1u << i;
      }
    if (cues == 0) cues = synth_cue::kGazeAversion;
    return cues;
  }

  void AddSed(double start, double dur, SynthCause cause, bool ebd) {
    SynthEpisode e;
    e.kind = SynthEpisode::kSed;
    e.cause = cause;
    e.start = start;
    e.end = start + dur;
    e.lead = rng.Uniform(0.0, 1.2);
    e.rise = rng.Uniform(0.5, 2.0);
    e.tail = rng.Uniform(0.8, 3.0);
    e.cues = PickCues(cause, ebd);
    // Some SEDs are barely visible, some are blatant.
    e.strength = static_cast<float>(rng.Uniform(0.3, 1.3));
    e.emotion = rng.Int(3);
    e.direction = rng.Bernoulli(0.5) ? 1.f : -1.f;
    x.episodes.push_back(e);
  }

  void Episodes() {
    const double t0 = x.interaction_start + 4;
    const bool leaves = x.leave_phase < 5;
    double limit = end_of_turns - 3;  // SEDs before the leave (or the scenario's end)
    // The EBD, the last SED before leaving, longer than the others.
    if (leaves) {
      const double dur = SedDuration(true);
      const double end = end_of_turns - rng.Uniform(0, 1.0);
      AddSed(std::max(t0, end - dur), std::min(dur, end - t0), SynthCause::kBoredom, true);
      limit = x.episodes.back().start - 2;
    }
    // Robot errors: a long pause often brings an SED a second or so later.
    for (double p : long_pauses) {
      if (p > limit || !rng.Bernoulli(0.55)) continue;
      const double s = p + rng.Uniform(0.8, 3.0), d = SedDuration(false);
      if (s + d < limit && Free(s, s + d, 1.5)) AddSed(s, d, SynthCause::kRobotError, false);
    }
    // Interruptions: another person talks to the user (often in multi-party, rarely otherwise).
    {
      double t = t0;
      while (true) {
        const bool multi = t < x.multi_until && x.multi_party;
        t += rng.Exponential(multi ? 80.0 : 400.0);
        if (t > limit) break;
        const double d = rng.Uniform(1.5, 6.0);
        if (rng.Bernoulli(0.62)) {
          const double dur = std::max(d, SedDuration(false));
          if (t + dur < limit && Free(t, t + dur, 1.5))
            AddSed(t, dur, SynthCause::kInterrupt, false);
        } else {
          SynthEpisode e;
          e.kind = SynthEpisode::kConfounder;
          e.cause = SynthCause::kInterrupt;
          e.start = t;
          e.end = t + rng.Uniform(0.8, 2.5);
          e.lead = 0.3;
          e.tail = 0.5;
          e.cues = synth_cue::kOtherVoice |
                   (rng.Bernoulli(0.6) ? uint32_t{synth_cue::kGazeAversion} : 0u);
          e.strength = static_cast<float>(rng.Uniform(0.3, 0.9));
          e.direction = rng.Bernoulli(0.5) ? 1.f : -1.f;
          x.episodes.push_back(e);
        }
      }
    }
    // Background SEDs (boredom, phone), rarer while the robot speaks, more frequent for users who
    // leave early.
    const double boost = x.leave_phase <= 1 ? 2.2 : (x.leave_phase == 2 ? 1.3 : 1.0);
    const int n = rng.Poisson(kSedPerSecond * boost * std::max(0.0, limit - t0));
    for (int i = 0, tries = 0; i < n && tries < 50 * n; ++tries) {
      const double s = rng.Uniform(t0, limit);
      if (Inside(x.turns, s) && !rng.Bernoulli(0.4)) continue;  // (turns hold Robot and User)
      const double d = SedDuration(false);
      if (s + d > limit || !Free(s, s + d, 1.5)) continue;
      AddSed(s, d, rng.Bernoulli(0.2) ? SynthCause::kPhone : SynthCause::kBoredom, false);
      ++i;
    }
    // The last SED of a user who stays is the longer kind too.
    if (!leaves) {
      SynthEpisode* last = nullptr;
      for (auto& e : x.episodes)
        if (e.kind == SynthEpisode::kSed && (!last || e.start > last->start)) last = &e;
      if (last) {
        double stop = std::min(last->start + SedDuration(true), end_of_turns - 1);
        for (const auto& e : x.episodes)
          if (&e != last && e.kind != SynthEpisode::kConfounder && e.start > last->start)
            stop = std::min(stop, e.start - 1.5);
        if (stop > last->end) last->end = stop;
      }
    }
    // A temporary breakdown: the user walks off for a few seconds and comes back.
    if (limit - t0 > 60 && rng.Bernoulli(0.18)) {
      for (int tries = 0; tries < 20; ++tries) {
        const double s = rng.Uniform(t0, limit), d = rng.Uniform(3, 12);
        if (s + d < limit && Free(s, s + d, 2.0)) {
          SynthEpisode e;
          e.kind = SynthEpisode::kTbd;
          e.start = s;
          e.end = s + d;
          e.lead = 1.0;
          e.tail = 1.0;
          e.cues = synth_cue::kStepBack | synth_cue::kTurnAway | synth_cue::kGazeAversion;
          e.strength = 1.5;
          e.direction = rng.Bernoulli(0.5) ? 1.f : -1.f;
          x.episodes.push_back(e);
          break;
        }
      }
    }
    // Confounders: engaged users briefly show the same cues (a glance away, a head movement,
    // a step, a frown) that nobody would call a decrease of engagement.
    {
      double t = x.interaction_start;
      while (true) {
        t += rng.Exponential(30.0);
        if (t > end_of_turns) break;
        const double d = rng.Uniform(0.6, 3.5);
        if (!Free(t, t + d, 0.5)) continue;
        SynthEpisode e;
        e.kind = SynthEpisode::kConfounder;
        e.start = t;
        e.end = t + d;
        e.lead = rng.Uniform(0.1, 0.6);
        e.tail = rng.Uniform(0.2, 0.8);
        static const uint32_t kChoices[] = {synth_cue::kGazeAversion, synth_cue::kHeadMotion,
                                            synth_cue::kStepBack,     synth_cue::kNoSmile,
                                            synth_cue::kNegativeAu,   synth_cue::kPhoneLook};
        e.cues = kChoices[rng.Int(6)];
        if (rng.Bernoulli(0.4)) e.cues |= kChoices[rng.Int(6)];
        e.strength = static_cast<float>(rng.Uniform(0.3, 1.2));
        e.emotion = rng.Int(3);
        e.direction = rng.Bernoulli(0.5) ? 1.f : -1.f;
        x.episodes.push_back(e);
      }
    }
    // The final breakdown: the user walks away.
    if (leaves) {
      SynthEpisode e;
      e.kind = SynthEpisode::kBd;
      e.start = end_of_turns;
      e.end = x.interaction_end;
      e.lead = 0.5;
      e.tail = 0;
      e.cues = synth_cue::kStepBack | synth_cue::kTurnAway | synth_cue::kGazeAversion;
      e.strength = 1.5;
      e.direction = rng.Bernoulli(0.5) ? 1.f : -1.f;
      x.episodes.push_back(e);
    }
    std::sort(x.episodes.begin(), x.episodes.end(),
              [](const SynthEpisode& a, const SynthEpisode& b) {
                return a.start - a.lead < b.start - b.lead;
              });
    // The truth tier.
    std::vector<const SynthEpisode*> labelled;
    for (const auto& e : x.episodes)
      if (e.kind != SynthEpisode::kConfounder) labelled.push_back(&e);
    std::sort(labelled.begin(), labelled.end(),
              [](const SynthEpisode* a, const SynthEpisode* b) { return a->start < b->start; });
    const SynthEpisode* last_sed = nullptr;
    for (const auto* e : labelled)
      if (e->kind == SynthEpisode::kSed) last_sed = e;
    for (const auto* e : labelled) {
      const char* v = e->kind == SynthEpisode::kTbd  ? "TBD"
                      : e->kind == SynthEpisode::kBd ? "BD"
                                                     : "SED";
      if (e == last_sed && leaves) v = "EBD";
      x.truth_engagement.push_back({e->start, e->end, v});
      if (e->kind == SynthEpisode::kSed) x.sed_causes.push_back(e->cause);
    }
  }

  // Users answer shorter when their engagement is down.
  void ShortenTurns() {
    for (auto& turn : x.turns) {
      if (turn.value != "User") continue;
      for (const auto& s : x.truth_engagement)
        if ((s.value == "SED" || s.value == "EBD") && turn.start >= s.start - 1 &&
            turn.start < s.end) {
          turn.end = turn.start + std::max(0.3, (turn.end - turn.start) * rng.Uniform(0.25, 0.7));
          break;
        }
    }
  }

  // The latent episode behind a truth segment (truth_engagement is built from the episodes).
  const SynthEpisode* EpisodeOf(const SynthSegment& s) const {
    for (const auto& e : x.episodes)
      if (e.kind != SynthEpisode::kConfounder && e.start == s.start && e.end == s.end) return &e;
    return nullptr;
  }

  // One annotator's view of the truth, a model of how two coders of the same video disagree (the
  // constants kAnnot* above). Each SED is missed the more often the shorter and the fainter it is,
  // and its boundaries are jittered; strong, long confounders (and rarely any moment) are marked
  // as SEDs; two SEDs separated by a short return to engagement are often coded as one (lumping),
  // and a long SED is sometimes cut by a brief look back (splitting, rarer: coders mark what they
  // see, and a re-engagement of under a second is easy to skip). The balance of omissions
  // (misses, lumps) against additions (false alarms, splits) keeps an annotator's segment count
  // near the truth's, as two coders of one protocol would be.
  void Annotate(int a) {
    SynthRng r(MixSeed(x.stream_seed, 77, static_cast<uint64_t>(a)));
    const double start_bias = a == 0 ? -0.15 : 0.15, end_bias = a == 0 ? 0.15 : -0.1;
    std::vector<SynthSegment> out, seds;
    for (const auto& s : x.truth_engagement) {
      const double dur = s.end - s.start;
      if (s.value == "TBD" || s.value == "BD") {
        out.push_back({s.start + r.Normal(0, 0.4), s.end + r.Normal(0, 0.4), s.value});
        continue;
      }
      // Faintness 0 (strength 1.3, blatant) .. 2 (strength 0.3), 1 on average.
      const SynthEpisode* ep = EpisodeOf(s);
      const double faint = ep ? (1.3 - ep->strength) / 0.5 : 1.0;
      const double p_miss =
          s.value == "EBD" ? kAnnotMissEbd
                           : kAnnotMissFloor + kAnnotMissShort * faint *
                                                   std::exp(-(dur - kSedMinS) / kAnnotMissScaleS);
      if (r.Bernoulli(p_miss)) continue;
      const double b = s.start + r.Normal(start_bias, kAnnotOnsetSdS + kAnnotOnsetSdRel * dur);
      double e = s.end + r.Normal(end_bias, kAnnotOffsetSdS + kAnnotOffsetSdRel * dur);
      if (e - b < 0.6) e = b + 0.6;
      seds.push_back({b, e, "SED"});
    }
    for (const auto& ep : x.episodes) {
      if (ep.kind != SynthEpisode::kConfounder) continue;
      const double salience = ep.strength / 0.75 * std::min(1.0, (ep.end - ep.start) / 2.0);
      if (!r.Bernoulli(kAnnotFalseAlarm * salience)) continue;
      const double b = ep.start + r.Normal(0.2, 0.4);
      seds.push_back({b, std::max(b + 0.8, ep.end + r.Normal(0.5, 0.5)), "SED"});
    }
    for (double t = x.interaction_start;;) {
      t += r.Exponential(kAnnotRandomEveryS);
      if (t > end_of_turns - 3) break;
      seds.push_back({t, t + r.Uniform(1, 4), "SED"});
    }
    std::sort(seds.begin(), seds.end(),
              [](const SynthSegment& p, const SynthSegment& q) { return p.start < q.start; });
    // Lumping: marks that overlap are one segment (a tier holds no overlaps); across an engaged gap
    // the chance falls with the gap's length. Never across a TBD or BD (`out` holds only those
    // yet): the user was away in between.
    auto away_between = [&out](double a, double b) {
      for (const auto& o : out)
        if (o.start < b && o.end > a) return true;
      return false;
    };
    std::vector<SynthSegment> lumped;
    for (const auto& s : seds) {
      if (!lumped.empty() && !away_between(lumped.back().end, s.start)) {
        const double gap = s.start - lumped.back().end;
        if (gap < 0 || r.Bernoulli(std::exp(-gap / kAnnotLumpScaleS))) {
          lumped.back().end = std::max(lumped.back().end, s.end);
          continue;
        }
      }
      lumped.push_back(s);
    }
    for (const auto& s : lumped) {
      if (s.end - s.start > kAnnotSplitMinS && r.Bernoulli(kAnnotSplit)) {
        const double cut = r.Uniform(s.start + 1.2, s.end - 1.2), gap = r.Uniform(0.2, 0.9);
        out.push_back({s.start, cut, "SED"});
        out.push_back({cut + gap, s.end, "SED"});
      } else {
        out.push_back(s);
      }
    }
    std::sort(out.begin(), out.end(),
              [](const SynthSegment& p, const SynthSegment& q) { return p.start < q.start; });
    // Non-overlapping, inside the interaction, at least 0.3 s long; the last SED before a BD is
    // the EBD.
    auto& inter = x.annotators_interaction[a];
    const double lo = inter.front().start, hi = inter.back().end;
    std::vector<SynthSegment> clean;
    for (auto s : out) {
      s.start = std::max(s.start, lo);
      s.end = std::min(s.end, hi);
      if (!clean.empty() && s.start < clean.back().end + 0.05) {
        if (s.value == "BD" || s.value == "TBD") {
          clean.back().end = s.start - 0.05;
          if (clean.back().end - clean.back().start < 0.3) clean.pop_back();
        } else {
          s.start = clean.back().end + 0.05;
        }
      }
      if (s.end - s.start >= 0.3) clean.push_back(s);
    }
    for (size_t i = 0; i < clean.size(); ++i) {
      if (clean[i].value == "EBD") clean[i].value = "SED";
      if (clean[i].value == "BD" && i > 0 && clean[i - 1].value == "SED")
        clean[i - 1].value = "EBD";
    }
    x.annotators_engagement[a] = std::move(clean);
  }

  void Interaction(int a) {
    SynthRng r(MixSeed(x.stream_seed, 78, static_cast<uint64_t>(a)));
    const double b = std::max(0.0, x.interaction_start + r.Normal(0, 0.3));
    const double e = std::min(x.duration, x.interaction_end + r.Normal(0, 0.3));
    auto& tier = x.annotators_interaction[a];
    if (x.multi_party && x.ends_single) {
      const double m = Clamp(x.multi_until + r.Normal(0, 1.5), b + 1, e - 1);
      tier.push_back({b, m, "Multi"});
      tier.push_back({m, e, "Mono"});
    } else {
      tier.push_back({b, e, x.multi_party ? "Multi" : "Mono"});
    }
  }
};

}  // namespace

SynthInteraction SimulateInteraction(const SynthOptions& options, int index) {
  const int n = std::max(1, options.interactions);
  SynthRng plan_rng(MixSeed(options.seed, static_cast<uint64_t>(n), 1));
  std::vector<int> party = Apportion(kPartyCounts, 3, n);
  std::vector<int> leave = Apportion(kLeaveCounts, 6, n);
  Shuffle(&party, &plan_rng);
  Shuffle(&leave, &plan_rng);

  SynthInteraction x;
  x.index = index;
  char id[16];
  std::snprintf(id, sizeof id, "u%04d", index + 1);
  x.id = id;
  x.stream_seed = MixSeed(options.seed, static_cast<uint64_t>(index), 2);
  Builder bld(x, MixSeed(options.seed, static_cast<uint64_t>(index), 3));
  SynthRng& rng = bld.rng;

  x.multi_party = party[index] != 0;
  x.ends_single = party[index] == 2;
  x.leave_phase = leave[index];
  x.openface_fps = std::array<double, 4>{15, 20, 25, 30}[rng.Int(4)];
  x.cue_scale = static_cast<float>(options.cue_strength);

  // Scenario: phases of a length drawn per user; leavers stop somewhere inside their phase.
  const double scale = options.duration_scale > 0 ? options.duration_scale : 1.0;
  const double length =
      std::max(kScenarioMinS, rng.LogNormal(kScenarioMeanS, kScenarioSdS)) * scale;
  x.interaction_start = rng.Uniform(1.0, 4.0);
  double t = x.interaction_start;
  for (int k = 0; k < 5; ++k) {
    x.phase_start[k] = t;
    t += length * kPhaseShare[k];
  }
  x.phase_start[5] = t;
  if (x.leave_phase < 5) {
    const int p = x.leave_phase;
    const double a = x.phase_start[p], b = x.phase_start[p + 1];
    bld.end_of_turns = a + (b - a) * rng.Uniform(0.1, 0.95);
    x.interaction_end = bld.end_of_turns + rng.Uniform(2.0, 6.0);  // the BD: walking away
  } else {
    bld.end_of_turns = x.phase_start[5];
    x.interaction_end = bld.end_of_turns + rng.Uniform(0.5, 3.0);
  }
  x.duration = x.interaction_end + rng.Uniform(1.0, 4.0);
  x.multi_until = x.interaction_end;
  if (x.ends_single)
    x.multi_until =
        x.interaction_start + (bld.end_of_turns - x.interaction_start) * rng.Uniform(0.15, 0.7);

  // The user.
  x.base_distance = rng.Uniform(0.5, 1.35);
  x.base_lateral = rng.Normal(0, 0.12);
  x.base_height = rng.Uniform(0.15, 0.45);
  x.gaze_yaw0 = rng.Normal(0, 0.08);
  x.gaze_pitch0 = rng.Normal(0.05, 0.08);
  x.head_yaw0 = rng.Normal(0, 0.1);
  x.head_pitch0 = rng.Normal(0.05, 0.1);
  x.head_roll0 = rng.Normal(0, 0.06);
  x.smile_rate = rng.Uniform(0.04, 0.14);
  x.expressiveness = rng.Uniform(0.5, 1.5);
  x.head_mobility = rng.Uniform(0.6, 1.6);
  x.f0_user = rng.Bernoulli(0.35) ? rng.Uniform(180, 240) : rng.Uniform(95, 150);  // 96/278 female
  x.voice_level = rng.Uniform(0.6, 1.4);
  x.ambient_noise = rng.Uniform(0.03, 0.15);
  for (auto& v : x.au_base) v = static_cast<float>(std::max(0.0, rng.Normal(0.35, 0.3)));

  bld.Turns();
  bld.Episodes();
  bld.ShortenTurns();
  for (int a = 0; a < 2; ++a) {
    bld.Interaction(a);
    bld.Annotate(a);
  }
  return x;
}

}  // namespace sed
