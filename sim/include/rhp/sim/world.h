#pragma once
// The ODE world of the table task.
//
// Contract:
//  - A World is built from a Task and a WorldConfig and owns every ODE object it creates (world,
//    space, bodies, geoms, joints, its own threading implementation). Worlds are independent:
//    several may be stepped concurrently from different threads (each World used by one thread
//    at a time). Stepping uses dWorldStep, which touches no process-global state, so results are
//    bit-identical whatever runs beside it.
//  - The gripper is dynamic, as on the arm: a palm body (no gravity) driven in the plane at a fixed
//    height by velocity motors whose force and torque are bounded by the cell's gripper description
//    (push_force, push_torque), and two finger bodies on slider joints driven at jaw_speed with
//    grip_force. A push against more than the tool can move stalls; it never tunnels.
//  - Grasping is physical: the fingers collide while closing, and an object is grasped only if
//    both fingers touch it when the close ends (stalled on it). No object is moved to fit the jaw.
//    A grasped object is held rigidly by the palm and stays on the table, so table friction acts
//    on it while it is carried (the tool's force limit must overcome it).
//  - `execute` runs one action: a straight-line motion of the tool reference at bounded speed,
//    then the jaw command, then settling until objects are still (or settle_max_s, or an object
//    has dropped). It never throws for a bad action: the target is clamped to the workspace.
//    If the tool ends the motion more than a tracking tolerance short of its target (a jammed
//    push), it stops where it is.
//  - `snapshot`/`restore` capture the full dynamic state. Restoring a snapshot and replaying the
//    same actions reproduces the trajectory bit for bit (restore-to-restore: restoring normalises
//    rotations, so compare two restored runs, not a restored run against the original).
//  - `snapshot_of_scene` builds the state of an observed scene (poses only, objects at rest, no
//    velocities): the real-to-sim path of the planner's root (see real_to_sim.h).

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "rhp/sim/action.h"
#include "rhp/sim/config.h"
#include "rhp/sim/types.h"

namespace rhp::sim {

/// The World's own state beside ODE's bodies: the tool's reference pose, the jaw command, the grasp
/// and the clock. The World keeps exactly this (it derives from it), so a snapshot copies it whole.
struct WorldScalarState {
  double gripper_x = 0.0;  ///< tool reference pose the motors hold (table frame)
  double gripper_y = 0.0;
  double gripper_yaw = 0.0;
  double jaw_gap = 0.0;  ///< commanded inner gap (open or closed); the actual one is in the bodies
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
  std::array<Body, 3> gripper{};  ///< palm, left finger (+y), right finger (-y)
};

/// What one executed action did.
struct ActionResult {
  bool workspace_clamped = false;  ///< the gripper target was outside the workspace
  bool grasped = false;            ///< a close command grasped an object
  int steps = 0;                   ///< ODE steps taken (motion + jaw + settling)
  bool settled = false;            ///< objects came to rest before settle_max_s
  bool stalled = false;            ///< the tool ended the motion short of its target (force limit)
};

/// What the world did during one follow() call.
struct FollowResult {
  bool grasped = false;   ///< a close ended with an object held
  bool released = false;  ///< an open let a held object go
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
  /// Follow mode, for a world driven from outside (the virtual cell: the tool follows the arm's
  /// measured pose). For `steps` ODE steps the tool's motors hold `tool_reference` (table frame)
  /// with `tool_velocity` as feed-forward (m/s, m/s, rad/s; the reference's rate), under the
  /// same force limits as execute(). A change of `jaw` starts a jaw motion, which may span
  /// several calls; when it ends (the fingers stop, as in execute()) a close grasps an object
  /// both fingers rest on. Opening releases a grasp at once. The jaw motion in progress is not
  /// part of a snapshot: follow mode and snapshot/restore are not mixed.
  FollowResult follow(const scene::PlanarPose& tool_reference,
                      const scene::PlanarPose& tool_velocity, JawCommand jaw, int steps);
  /// True while a jaw motion started by follow() has not ended.
  [[nodiscard]] bool jaw_moving() const;
  /// Every free (not grasped) object slower than the settle thresholds.
  [[nodiscard]] bool objects_at_rest() const;

  [[nodiscard]] WorldSnapshot snapshot() const;
  /// The state of an observed scene in a World of `model`: objects upright at rest at the observed
  /// planar poses, the tool at the observed pose and jaw gap, the observed grasp, no velocities.
  /// The scene must list the model's objects in order (throws std::invalid_argument).
  [[nodiscard]] static WorldSnapshot snapshot_of_scene(const Task& model, const WorldConfig& config,
                                                       const SceneState& scene);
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
  int follow_jaw_steps_ = -1;  ///< steps into a follow() jaw motion, -1 when none is running
  int follow_jaw_slow_steps_ = 0;
};

/// Calls dInitODE2 once per process and dAllocateODEDataForThread once per calling thread. Every
/// World method calls it; call it yourself before using raw ODE in a new thread.
void ensure_ode_ready_for_this_thread();
/// Number of non-fatal ODE messages (warnings) so far in this process.
std::uint64_t ode_message_count();

}  // namespace rhp::sim
