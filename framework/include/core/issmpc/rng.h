#pragma once
// A small, portable, seedable random number generator (xoshiro256** seeded by SplitMix64) with its
// own uniform and normal transforms, so results are bit-identical across standard libraries, and
// independent streams per experiment/scenario index so results do not depend on the thread count.
#include <cstdint>

namespace issmpc {

class Rng {
 public:
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0);
  std::uint64_t NextU64();
  /// Uniform in [0, 1).
  double Uniform();
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [lo, hi] (inclusive).
  std::int64_t UniformInt(std::int64_t lo, std::int64_t hi);
  /// Standard normal (Box–Muller; one of each pair is cached).
  double Normal();
  double Normal(double mean, double std) { return mean + std * Normal(); }

 private:
  std::uint64_t s_[4];
  bool has_cached_ = false;
  double cached_ = 0.0;
};

}  // namespace issmpc
