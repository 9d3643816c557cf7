#pragma once
// The ODE world of the table task.
//
// Contract:
//  - A World is built from a Task and a WorldConfig and owns every ODE object it creates (world,
//    space, bodies, geoms, joints, its own threading implementation). Worlds are independent:
//    several may be stepped concurrently from different threads (each World used by one thread
//    at a time). Stepping uses dWorldStep, which touches no process-global state, so results are
//    bit-identical whatever runs beside it.
//  - The gripper is one kinematic body (two finger boxes) moved in the plane at a fixed height;
//    pushing is contact with the fingers, grasping welds the object between the closed fingers
//    to the gripper (lifted `grasp_lift` off the table).
//  - `execute` runs one action: a straight-line motion at bounded speed, then the jaw command,
//    then settling until objects are still (or settle_max_s). It never throws for a bad action:
//    the gripper target is clamped to the workspace.
//  - `snapshot`/`restore` capture the full dynamic state. Restoring a snapshot and replaying the
//    same actions reproduces the trajectory bit for bit (restore-to-restore: restoring normalises
//    rotations, so compare two restored runs, not a restored run against the original).

#include <cstdint>
#include <memory>
#include <vector>

#include "rhp/sim/action.h"
#include "rhp/sim/config.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

/// The World's own state beside ODE's bodies: the kinematic gripper, the grasp and the clock.
/// The World keeps exactly this (it derives from it), so a snapshot copies it whole.
struct WorldScalarState {
  double gripper_x = 0.0;
  double gripper_y = 0.0;
  double gripper_yaw = 0.0;
  double jaw_gap = 0.0;
  bool jaw_closed = false;
  int grasped = -1;  ///< index of the grasped object, or -1
  double sim_time_s = 0.0;
  std::uint64_t steps = 0;
};

/// Full dynamic state of a World (everything `execute` reads that can change).
struct WorldSnapshot : WorldScalarState {
  struct Body {
    std::array<double, 3> position{};
    std::array<double, 4> quaternion{};  ///< (w, x, y, z)
    std::array<double, 3> linear_velocity{};
    std::array<double, 3> angular_velocity{};
  };
  std::vector<Body> objects;
};

/// What one executed action did.
struct ActionResult {
  bool workspace_clamped = false;  ///< the gripper target was outside the workspace
  bool grasped = false;            ///< a close command grasped an object
  int steps = 0;                   ///< ODE steps taken (motion + jaw + settling)
  bool settled = false;            ///< objects came to rest before settle_max_s
};

class World {
 public:
  World(const Task& task, const WorldConfig& config);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// Executes one action (see the contract above).
  ActionResult execute(const Action& action);
  /// Advances the simulation by `steps` raw ODE steps with the gripper at rest.
  void step(int steps);

  [[nodiscard]] WorldSnapshot snapshot() const;
  /// Restores a snapshot taken from a World of the same task. Throws std::invalid_argument if the
  /// snapshot's object count differs.
  void restore(const WorldSnapshot& snapshot);

  [[nodiscard]] SceneState scene_state() const;
  /// Writes the scene state into `out`, reusing its storage.
  void scene_state(SceneState& out) const;

  /// True if object `index` has left the table (centre outside the table's footprint, or fallen
  /// drop_depth below its resting height).
  [[nodiscard]] bool is_dropped(int index) const;
  [[nodiscard]] bool any_dropped() const;
  /// Target centre inside the target region (planar distance <= region radius).
  [[nodiscard]] bool target_in_region() const;

  [[nodiscard]] const Task& task() const { return task_; }
  [[nodiscard]] const WorldConfig& config() const { return config_; }
  [[nodiscard]] std::uint64_t total_steps() const;

 private:
  struct Impl;
  Task task_;
  WorldConfig config_;
  std::unique_ptr<Impl> impl_;
};

/// Calls dInitODE2 once per process and dAllocateODEDataForThread once per calling thread. Every
/// World method calls it; call it yourself before using raw ODE in a new thread.
void ensure_ode_ready_for_this_thread();
/// Number of non-fatal ODE messages (warnings) so far in this process.
std::uint64_t ode_message_count();

}  // namespace rhp::sim
