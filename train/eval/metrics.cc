#include "sedmon/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace sed {

double Confusion::Accuracy() const { return total() > 0 ? (tp + tn) / total() : 0.0; }

double Confusion::MacroF1() const {
  auto f1 = [](double tp, double fp, double fn) {
    const double d = 2 * tp + fp + fn;
    return d > 0 ? 2 * tp / d : 0.0;
  };
  return 0.5 * (f1(tp, fp, fn) + f1(tn, fn, fp));
}

double Confusion::BalancedAccuracy() const {
  const double r1 = (tp + fn) > 0 ? tp / (tp + fn) : 0.0;
  const double r0 = (tn + fp) > 0 ? tn / (tn + fp) : 0.0;
  return 0.5 * (r0 + r1);
}

Confusion& Confusion::operator+=(const Confusion& o) {
  tn += o.tn;
  fp += o.fp;
  fn += o.fn;
  tp += o.tp;
  return *this;
}

Confusion ConfusionAt(const std::vector<float>& p, const std::vector<int8_t>& y, double threshold,
                      TieRule tie) {
  Confusion c;
  for (size_t i = 0; i < p.size(); ++i) {
    const bool pred = DecidesSed(p[i], threshold, tie);
    if (y[i])
      (pred ? c.tp : c.fn) += 1;
    else
      (pred ? c.fp : c.tn) += 1;
  }
  return c;
}

double RocAuc(const std::vector<float>& p, const std::vector<int8_t>& y) {
  std::vector<size_t> order(p.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] < p[b]; });
  // Mid-ranks for ties; AUC = (R1 - n1 (n1 + 1) / 2) / (n1 n0).
  double rank_sum = 0;
  int64_t n1 = 0;
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j < order.size() && p[order[j]] == p[order[i]]) ++j;
    const double mid = 0.5 * (static_cast<double>(i + 1) + static_cast<double>(j));
    for (size_t k = i; k < j; ++k) {
      if (y[order[k]]) {
        rank_sum += mid;
        ++n1;
      }
    }
    i = j;
  }
  const auto n0 = static_cast<int64_t>(p.size()) - n1;
  if (n1 == 0 || n0 == 0) return std::numeric_limits<double>::quiet_NaN();
  return (rank_sum - 0.5 * static_cast<double>(n1) * static_cast<double>(n1 + 1)) /
         (static_cast<double>(n1) * static_cast<double>(n0));
}

std::vector<RocPoint> RocCurve(const std::vector<float>& p, const std::vector<int8_t>& y) {
  std::vector<size_t> order(p.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] > p[b]; });
  int64_t pos = 0, neg = 0;
  for (int8_t v : y) (v ? pos : neg)++;
  std::vector<RocPoint> out{{0, 0, std::numeric_limits<double>::infinity()}};
  if (pos == 0 || neg == 0) return out;
  int64_t tp = 0, fp = 0;
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j < order.size() && p[order[j]] == p[order[i]]) {
      (y[order[j]] ? tp : fp)++;
      ++j;
    }
    out.push_back({static_cast<double>(fp) / neg, static_cast<double>(tp) / pos, p[order[i]]});
    i = j;
  }
  return out;
}

BalancedResult BalancedEvaluation(const std::vector<float>& p, const std::vector<int8_t>& y,
                                  double threshold, TieRule tie, int draws, uint64_t seed) {
  BalancedResult r;
  std::vector<size_t> pos, neg;
  for (size_t i = 0; i < y.size(); ++i) (y[i] ? pos : neg).push_back(i);
  if (pos.empty() || neg.empty() || draws <= 0) {
    r.accuracy = r.f1 = std::numeric_limits<double>::quiet_NaN();
    return r;
  }
  const bool sed_minority = pos.size() <= neg.size();
  const std::vector<size_t>& minority = sed_minority ? pos : neg;
  std::vector<size_t> majority = sed_minority ? neg : pos;
  r.per_class = static_cast<int64_t>(minority.size());
  r.draws = draws;
  std::mt19937_64 rng(seed);
  for (int d = 0; d < draws; ++d) {
    // Partial Fisher-Yates: the first |minority| entries become a uniform sample without
    // replacement.
    for (size_t k = 0; k < minority.size(); ++k) {
      const size_t j = k + static_cast<size_t>(rng() % (majority.size() - k));
      std::swap(majority[k], majority[j]);
    }
    Confusion c;
    auto add = [&](size_t i) {
      const bool pred = DecidesSed(p[i], threshold, tie);
      if (y[i])
        (pred ? c.tp : c.fn) += 1;
      else
        (pred ? c.fp : c.tn) += 1;
    };
    for (size_t i : minority) add(i);
    for (size_t k = 0; k < minority.size(); ++k) add(majority[k]);
    r.accuracy += c.Accuracy() / draws;
    r.f1 += c.MacroF1() / draws;
    r.confusion.tn += c.tn / draws;
    r.confusion.fp += c.fp / draws;
    r.confusion.fn += c.fn / draws;
    r.confusion.tp += c.tp / draws;
  }
  return r;
}

Reliability ReliabilityDiagram(const std::vector<float>& p, const std::vector<int8_t>& y,
                               int num_bins) {
  Reliability r;
  r.bins.resize(num_bins);
  for (int b = 0; b < num_bins; ++b) {
    r.bins[b].lo = static_cast<double>(b) / num_bins;
    r.bins[b].hi = static_cast<double>(b + 1) / num_bins;
  }
  for (size_t i = 0; i < p.size(); ++i) {
    int b = static_cast<int>(p[i] * num_bins);
    b = std::clamp(b, 0, num_bins - 1);
    ReliabilityBin& bin = r.bins[b];
    ++bin.count;
    bin.mean_p += p[i];
    bin.frac_positive += y[i];
  }
  for (ReliabilityBin& bin : r.bins) {
    if (bin.count == 0) continue;
    bin.mean_p /= bin.count;
    bin.frac_positive /= bin.count;
    r.ece += static_cast<double>(bin.count) / static_cast<double>(p.size()) *
             std::fabs(bin.frac_positive - bin.mean_p);
  }
  return r;
}

}  // namespace sed
