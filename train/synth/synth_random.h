#pragma once
// The synthetic corpus' random numbers: std::mt19937_64 bits turned into uniform, normal and
// lognormal draws by our own code, so the corpus' bytes do not depend on the standard library's
// distributions (which differ between implementations). Internal to train/synth*.cc.
// Thread-safety: one SynthRng per thread.

#include <cmath>
#include <cstdint>
#include <random>

namespace sed::synth_internal {

inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// A seed for stream `salt` of item `index` of the corpus `seed`.
inline uint64_t MixSeed(uint64_t seed, uint64_t index, uint64_t salt) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ index) + salt);
}

class SynthRng {
 public:
  explicit SynthRng(uint64_t seed) : gen_(seed) {}

  uint64_t Bits() { return gen_(); }
  // [0, 1), 53 random bits.
  double Uniform() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  // 0 .. n-1. REQUIRES: n > 0.
  int Int(int n) { return static_cast<int>(Uniform() * n); }
  bool Bernoulli(double p) { return Uniform() < p; }
  // Standard normal by Box-Muller (both values used).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = 0;
    do u1 = Uniform();
    while (u1 <= 0);
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2 * M_PI * u2);
  }
  double Normal(double mean, double sd) { return mean + sd * Normal(); }
  // Lognormal with the given mean and standard deviation (of the variable itself).
  double LogNormal(double mean, double sd) {
    const double s2 = std::log(1.0 + (sd * sd) / (mean * mean));
    const double mu = std::log(mean) - 0.5 * s2;
    return std::exp(mu + std::sqrt(s2) * Normal());
  }
  double Exponential(double mean) { return -mean * std::log(1.0 - Uniform()); }
  // Poisson by counting exponential gaps (small means only).
  int Poisson(double mean) {
    int n = 0;
    double t = Exponential(1.0);
    while (t < mean) {
      ++n;
      t += Exponential(1.0);
    }
    return n;
  }
  // A cheap approximately standard normal value for per-sample noise: the sum of four 16-bit
  // uniforms (Irwin-Hall), scaled to variance 1, from one 64-bit draw.
  float FastNormal() {
    const uint64_t b = gen_();
    const double s =
        static_cast<double>((b & 0xffff) + ((b >> 16) & 0xffff) + ((b >> 32) & 0xffff) + (b >> 48));
    constexpr double kMean = 4 * 32767.5;
    constexpr double kInvSd = 1.0 / 37837.22;  // sqrt(4 * (65536^2 - 1) / 12)
    return static_cast<float>((s - kMean) * kInvSd);
  }

 private:
  std::mt19937_64 gen_;
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace sed::synth_internal
