#pragma once
// Seeded, reproducible task generation. generate(seed, index) depends on nothing but its
// arguments and the configs: the same (seed, index) gives the same Task on every run and thread.

#include <cstdint>

#include "rhp/sim/config.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

/// A small, portable PRNG stream (splitmix64-seeded xoshiro256**): identical output on every
/// platform and standard library, unlike std:: distributions.
class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0);
  std::uint64_t next_u64();
  /// Uniform in [0, 1).
  double uniform();
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi].
  int uniform_int(int lo, int hi);
  /// Standard normal (Box–Muller, no cached pair: each call consumes two draws).
  double normal();
  /// A stream derived from (seed, stream) — e.g. one per task index or roll-out index.
  static Rng derive(std::uint64_t seed, std::uint64_t stream);

 private:
  std::uint64_t s_[4];
};

class TaskGenerator {
 public:
  TaskGenerator(const TaskConfig& task, const WorldConfig& world);
  /// Throws std::runtime_error if the configuration leaves no room to place the objects.
  [[nodiscard]] Task generate(std::uint64_t seed, int index) const;

 private:
  TaskConfig task_;
  WorldConfig world_;
};

}  // namespace rhp::sim
