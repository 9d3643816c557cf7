#pragma once
// The world of the virtual cell: an ODE table whose tool follows the arm.
//
// The stand-in for the real world. The planner never sees this world:
// it sees what an observer of it reports (observe(): object poses with noise, the tool from the
// arm, no masses) and the cell's catalogue of the objects laid out (prepare(): shapes and the
// priors of their masses and frictions). The executed masses and frictions are perturbed from
// the catalogue's (sim/execution.h), so the planner's model and the executed world differ as
// on a robot.
//
// Contract:
//  - A thread of its own (start()/stop()) steps the world in real time, one ODE step
//    (sim.world.step_s) per period. Each step reads the arm's measured joints from the
//    JointReader, maps them through the arm's kinematics to the tool pose (cell frame, then
//    table frame through the table placement) and makes the world's tool follow that pose
//    (World::follow), with the pose's rate as feed-forward. The jaw closes while the gripper
//    joint is below the middle of its open and closed openings. A late period is caught up by
//    at most kMaxCatchUpSteps steps; beyond that the world falls behind wall time (counted).
//  - prepare(k) picks task k of TaskGenerator(task_seed, k) (region optionally overridden) and
//    clears the table; lay_out() places its objects, refused while the tool is farther than
//    kLayoutTolerance from the task's start pose (objects could be laid out under the tool).
//  - observe()/truth() are thread-safe and never wait for a step.
//  - A reader that reports no joints (the drives are not up) leaves the world as it is.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "rhp/hal/arm/arm_model.h"
#include "rhp/scene/action.h"
#include "rhp/scene/frames.h"
#include "rhp/scene/scene.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task.h"
#include "rhp/sim/task_generator.h"

namespace rhp::sim {
class World;
}

namespace rhp::app {

struct CellWorldOptions {
  sim::SimConfig sim;  ///< world, task profile, execution (perturbation and observation noise)
  hal::arm::ArmModel arm;
  scene::TablePlacement table;
  double jaw_open_m = 0.08;  ///< gripper joint opening of the open jaw
  double jaw_closed_m = 0.0;
  std::uint64_t task_seed = 1;
};

struct CellWorldStats {
  std::uint64_t steps = 0;
  std::uint64_t late_periods = 0;     ///< periods that began later than one period after their due
  std::uint64_t dropped_periods = 0;  ///< periods skipped beyond the catch-up bound
};

class CellWorld {
 public:
  /// Fills the arm's measured joints (rad, m); false when none are known yet.
  using JointReader = std::function<bool(hal::arm::JointVector&)>;
  static constexpr int kMaxCatchUpSteps = 5;
  static constexpr double kLayoutTolerance = 0.01;    ///< m
  static constexpr double kLayoutYawTolerance = 0.1;  ///< rad, modulo the jaw's half turn

  CellWorld(CellWorldOptions options, JointReader joints);
  ~CellWorld();
  CellWorld(const CellWorld&) = delete;
  CellWorld& operator=(const CellWorld&) = delete;

  void start();
  void stop();

  /// Task `index` of the cell's stream, as the cell's catalogue describes it (nominal masses
  /// and frictions, the region, the tool's start pose, table frame). Clears the table.
  sim::Task prepare(int index, std::optional<double> region_x = std::nullopt,
                    std::optional<double> region_y = std::nullopt,
                    std::optional<double> region_radius = std::nullopt);
  /// Lays out the prepared task with the tool where the arm is. Throws std::runtime_error when
  /// nothing is prepared, no joints are known, or the tool is away from the start pose.
  void lay_out();
  /// The table without objects (a stopped task).
  void clear();

  /// An observation of the table (fresh noise each call); false when nothing is laid out.
  bool observe(scene::SceneState& out);
  /// The executed world's exact scene (for tests and reports, which say so); false when clear.
  /// `at_rest`: every free object is still and no jaw motion is running.
  bool truth(scene::SceneState& out, bool* at_rest = nullptr) const;
  /// The tool pose (table frame) the arm's joints give, false if no joints are known.
  bool tool_pose(scene::PlanarPose& out) const;

  [[nodiscard]] CellWorldStats stats() const;
  [[nodiscard]] const CellWorldOptions& options() const { return options_; }

 private:
  void run();
  void step_once();

  CellWorldOptions options_;
  JointReader joints_;
  mutable std::mutex mutex_;  ///< guards everything below
  std::optional<sim::Task> prepared_;
  std::unique_ptr<sim::World> world_;
  scene::SceneState truth_;
  bool at_rest_ = true;
  std::optional<scene::PlanarPose> last_tool_;  ///< table frame, for the feed-forward rate
  sim::Rng noise_;
  std::uint64_t layouts_ = 0;
  CellWorldStats stats_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// The jaw command a gripper joint opening means (closed below the middle of open and closed).
[[nodiscard]] scene::JawCommand jaw_from_opening(double opening_m, double open_m,
                                                 double closed_m) noexcept;

}  // namespace rhp::app
