#pragma once
// Seeded, reproducible task generation. generate(seed, index) depends on nothing but its
// arguments and the configs: the same (seed, index) gives the same Task on every run and thread.
// The distribution is TaskConfig::profile's (see TaskProfile and TaskConfig in config.h);
// analyse_task measures what a task is made of, for tests and reports.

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

/// Geometric features of a task, measured by analyse_task with the config's definitions.
struct TaskFeatures {
  int clutter = 0;  ///< objects besides the target
  /// A clutter object whose centre projects onto the target-to-region segment between
  /// blocker_min_fraction and blocker_max_fraction of its length, at a lateral distance from it
  /// below the sum of the target's and its inscribed half-widths (min side / 2): a straight push
  /// of the target towards the region hits it whatever the orientations.
  bool has_blocker = false;
  int blocker_index = -1;  ///< the first such object, or -1
  /// Clutter objects within surrounder_gap_max (FCL gap) of the target.
  int surrounders = 0;
  /// Share of 36 approach directions (10 degree steps) from which the open jaw, moving straight in
  /// over 0.15 m to be centred on the target, sweeps a finger through some clutter object (the
  /// target itself ignored; the palm passes above the objects).
  double jaw_blocked_fraction = 0.0;
  /// The region centre lies at most region_edge_distance_max from a table edge.
  bool region_near_edge = false;
  /// The nearest edge to the region centre: 0 = +x, 1 = -x, 2 = +y, 3 = -y.
  int region_edge = -1;
  double region_edge_distance = 0.0;  ///< region centre to its nearest edge (m)
  /// Some clutter object lies between the target and the region's nearest edge: its centre is
  /// nearer that edge than the target's, and along the edge within the span of target and region
  /// widened by region_radius.
  bool clutter_towards_edge = false;
  double target_min_width = 0.0;  ///< narrowest footprint width of the target (m)
  /// The target's narrowest width exceeds the open jaw gap: it can only be pushed.
  bool target_push_only = false;
  /// The target's narrowest width is at most the open jaw gap - grasp_margin.
  bool target_graspable = false;
  double target_region_distance = 0.0;  ///< centre to centre (m)
  double min_object_clearance = 0.0;    ///< smallest FCL gap over all object pairs (m; inf if one)
  double min_clutter_edge_distance = 0.0;  ///< clutter footprints' bounding boxes to the edges (m)
};

/// Measures `task` with `config`'s definitions (blocker fractions, surrounder gap, region edge
/// distance, grasp margin) and `world`'s table and gripper. Works on tasks of either profile.
TaskFeatures analyse_task(const Task& task, const TaskConfig& config, const WorldConfig& world);

/// Narrowest width of an object's footprint (box: its shorter side; cylinder: its diameter).
double footprint_min_width(const ObjectSpec& spec);

/// Throws std::invalid_argument (naming the keys) if `task` cannot produce tasks with `world`'s
/// table and gripper. Both profiles: clutter counts within 0..4 and ordered size ranges. Hard
/// profile also: ordered hard-only ranges, surrounder_gap_min >= min_clearance, a graspable target
/// size at most jaw_open_gap - grasp_margin, a push-only size within push_only_max_width, room
/// for a region away from the edges.
void check_task_config(const TaskConfig& task, const WorldConfig& world);

class TaskGenerator {
 public:
  /// Throws std::invalid_argument if the configs make the profile's tasks impossible
  /// (check_task_config).
  TaskGenerator(const TaskConfig& task, const WorldConfig& world);
  /// Sparse profile: throws std::runtime_error if the configuration leaves no room to place the
  /// objects. Hard profile: rejection sampling with bounded attempts; a failed attempt retries on
  /// a sub-stream derived from (seed, index, attempt); throws std::runtime_error only after many
  /// failed attempts (a configuration too crowded to build).
  [[nodiscard]] Task generate(std::uint64_t seed, int index) const;

 private:
  [[nodiscard]] Task generate_sparse(std::uint64_t seed, int index) const;
  [[nodiscard]] Task generate_hard(std::uint64_t seed, int index) const;

  TaskConfig task_;
  WorldConfig world_;
};

}  // namespace rhp::sim
