#include "sedmon/bootstrap.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>

namespace sed {

const std::array<const char*, kNumBootstrapMetrics> kBootstrapMetricNames = {
    "auc", "balanced_accuracy", "f1"};

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One scorer's windows in ascending score order, laid out for a sequential pass per resample.
struct SortedScorer {
  std::vector<int> group;  // group of the k-th lowest score
  std::vector<int8_t> y;
  std::vector<uint8_t> tie_end;  // 1 where the k-th score differs from the next one
};

struct Counts {
  double tp = 0, fn = 0, tn = 0, fp = 0;
};

double MacroF1Balanced(Counts c) {
  const double pos = c.tp + c.fn, neg = c.tn + c.fp;
  if (pos <= 0 || neg <= 0) return kNaN;
  const double s = pos / neg;  // the engaged windows weighted down to as many as the SED ones
  c.tn *= s;
  c.fp *= s;
  auto f1 = [](double tp, double fp, double fn) {
    const double d = 2 * tp + fp + fn;
    return d > 0 ? 2 * tp / d : 0.0;
  };
  return 0.5 * (f1(c.tp, c.fp, c.fn) + f1(c.tn, c.fn, c.fp));
}

double BalancedAccuracy(const Counts& c) {
  const double pos = c.tp + c.fn, neg = c.tn + c.fp;
  if (pos <= 0 || neg <= 0) return kNaN;
  return 0.5 * (c.tp / pos + c.tn / neg);
}

// Adds one stratum's Mann-Whitney numerator and pair count.
void AddAuc(const SortedScorer& s, const std::vector<double>& group_weight, double* num,
            double* pairs) {
  double n = 0, neg_below = 0, wpos = 0, wneg = 0;
  double tie_pos = 0, tie_neg = 0;
  for (size_t k = 0; k < s.y.size(); ++k) {
    const double w = group_weight[s.group[k]];
    (s.y[k] ? tie_pos : tie_neg) += w;
    if (s.tie_end[k]) {
      n += tie_pos * (neg_below + 0.5 * tie_neg);
      neg_below += tie_neg;
      wpos += tie_pos;
      wneg += tie_neg;
      tie_pos = tie_neg = 0;
    }
  }
  *num += n;
  *pairs += wpos * wneg;
}

double Auc(const std::vector<SortedScorer>& strata, const std::vector<double>& group_weight) {
  double num = 0, pairs = 0;
  for (const SortedScorer& s : strata) AddAuc(s, group_weight, &num, &pairs);
  return pairs > 0 ? num / pairs : kNaN;
}

// One SortedScorer per stratum; `key(i)` is the weight index of window i.
template <typename Key>
std::vector<SortedScorer> SortByStratum(const ScoredWindows& w, int scorer, Key key) {
  int strata = 1;
  for (int s : w.stratum) strata = std::max(strata, s + 1);
  std::vector<std::vector<size_t>> members(strata);
  for (size_t i = 0; i < w.y.size(); ++i)
    members[w.stratum.empty() ? 0 : w.stratum[i]].push_back(i);
  const std::vector<float>& p = w.score[scorer];
  std::vector<SortedScorer> out(strata);
  for (int st = 0; st < strata; ++st) {
    std::vector<size_t>& order = members[st];
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] < p[b]; });
    for (size_t k = 0; k < order.size(); ++k) {
      out[st].group.push_back(key(order[k]));
      out[st].y.push_back(w.y[order[k]]);
      out[st].tie_end.push_back(k + 1 == order.size() || p[order[k + 1]] != p[order[k]]);
    }
  }
  return out;
}

Interval Percentiles(double estimate, std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  Interval r{estimate, kNaN, kNaN};
  if (v.empty()) return r;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {
    const double pos = q * static_cast<double>(v.size() - 1);
    const size_t i = static_cast<size_t>(pos);
    const double f = pos - static_cast<double>(i);
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
  };
  r.lo = at(0.025);
  r.hi = at(0.975);
  return r;
}

}  // namespace

std::array<double, kNumBootstrapMetrics> WeightedMetrics(const ScoredWindows& w, int scorer,
                                                         const std::vector<double>& weight) {
  // Every window its own weight.
  const std::vector<SortedScorer> s =
      SortByStratum(w, scorer, [](size_t i) { return static_cast<int>(i); });
  Counts c;
  for (size_t i = 0; i < w.y.size(); ++i) {
    const bool d = w.decision[scorer][i] != 0;
    if (w.y[i])
      (d ? c.tp : c.fn) += weight[i];
    else
      (d ? c.fp : c.tn) += weight[i];
  }
  return {Auc(s, weight), BalancedAccuracy(c), MacroF1Balanced(c)};
}

BootstrapResult BootstrapIntervals(const ScoredWindows& w, int reference, int resamples,
                                   uint64_t seed) {
  const size_t n = w.y.size();
  const int scorers = static_cast<int>(w.score.size());
  // Groups renumbered 0..G-1; a window's key is (group, replicate), G * R of them.
  std::map<int, int> id;
  std::vector<int> g(n);
  for (size_t i = 0; i < n; ++i)
    g[i] = id.emplace(w.group[i], static_cast<int>(id.size())).first->second;
  const int groups = static_cast<int>(id.size());
  int replicates = 1;
  for (int r : w.replicate) replicates = std::max(replicates, r + 1);
  const int keys = groups * replicates;
  std::vector<int> key(n);
  for (size_t i = 0; i < n; ++i)
    key[i] = g[i] * replicates + (w.replicate.empty() ? 0 : w.replicate[i]);

  std::vector<std::vector<SortedScorer>> sorted(scorers);
  std::vector<std::vector<Counts>> counts(scorers, std::vector<Counts>(keys));
  for (int s = 0; s < scorers; ++s) {
    sorted[s] = SortByStratum(w, s, [&](size_t i) { return key[i]; });
    for (size_t i = 0; i < n; ++i) {
      Counts& c = counts[s][key[i]];
      const bool d = w.decision[s][i] != 0;
      if (w.y[i])
        (d ? c.tp : c.fn) += 1;
      else
        (d ? c.fp : c.tn) += 1;
    }
  }
  auto metrics_of = [&](int s, const std::vector<double>& kw) {
    Counts c;
    for (int k = 0; k < keys; ++k) {
      c.tp += kw[k] * counts[s][k].tp;
      c.fn += kw[k] * counts[s][k].fn;
      c.tn += kw[k] * counts[s][k].tn;
      c.fp += kw[k] * counts[s][k].fp;
    }
    return std::array<double, kNumBootstrapMetrics>{Auc(sorted[s], kw), BalancedAccuracy(c),
                                                    MacroF1Balanced(c)};
  };

  BootstrapResult r;
  r.resamples = resamples;
  std::vector<std::array<double, kNumBootstrapMetrics>> estimate(scorers);
  const std::vector<double> ones(keys, 1.0);
  for (int s = 0; s < scorers; ++s) estimate[s] = metrics_of(s, ones);
  // samples[s][m][b]
  std::vector<std::array<std::vector<double>, kNumBootstrapMetrics>> samples(scorers);
  std::mt19937_64 rng(seed);
  std::vector<double> gw(groups), rw(replicates, 1.0), kw(keys);
  for (int b = 0; b < resamples; ++b) {
    std::fill(gw.begin(), gw.end(), 0.0);
    for (int k = 0; k < groups; ++k) gw[rng() % static_cast<uint64_t>(groups)] += 1.0;
    // Without replicates no draw: the intervals of one seed are those of before seeds existed.
    if (!w.replicate.empty()) {
      std::fill(rw.begin(), rw.end(), 0.0);
      for (int k = 0; k < replicates; ++k) rw[rng() % static_cast<uint64_t>(replicates)] += 1.0;
    }
    for (int k = 0; k < groups; ++k)
      for (int q = 0; q < replicates; ++q) kw[k * replicates + q] = gw[k] * rw[q];
    for (int s = 0; s < scorers; ++s) {
      const auto m = metrics_of(s, kw);
      for (int j = 0; j < kNumBootstrapMetrics; ++j) samples[s][j].push_back(m[j]);
    }
  }
  r.metrics.resize(scorers);
  r.difference.resize(scorers);
  for (int s = 0; s < scorers; ++s) {
    for (int j = 0; j < kNumBootstrapMetrics; ++j) {
      r.metrics[s][j] = Percentiles(estimate[s][j], samples[s][j]);
      std::vector<double> d(resamples);
      for (int b = 0; b < resamples; ++b) d[b] = samples[s][j][b] - samples[reference][j][b];
      r.difference[s][j] = Percentiles(estimate[s][j] - estimate[reference][j], d);
    }
  }
  return r;
}

}  // namespace sed
