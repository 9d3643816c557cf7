#include "rhp/app/cell_world.h"

#include <time.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "rhp/sim/execution.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::app {

namespace {

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

/// Stream of the executed (perturbed) task of layout k, and of the observation noise: one per
/// purpose, so that neither depends on how often the other was drawn.
constexpr std::uint64_t kExecutionStream = 0x7669727475616c31ULL;  // "virtual1"
constexpr std::uint64_t kNoiseStream = 0x7669727475616c32ULL;

}  // namespace

scene::JawCommand jaw_from_opening(double opening_m, double open_m, double closed_m) noexcept {
  return opening_m < 0.5 * (open_m + closed_m) ? scene::JawCommand::kClose
                                               : scene::JawCommand::kOpen;
}

CellWorld::CellWorld(CellWorldOptions options, JointReader joints)
    : options_(std::move(options)),
      joints_(std::move(joints)),
      noise_(sim::Rng::derive(options_.task_seed, kNoiseStream)) {
  if (!joints_) throw std::invalid_argument("CellWorld: no joint reader");
}

CellWorld::~CellWorld() {
  stop();
}

void CellWorld::start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { run(); });
}

void CellWorld::stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

bool CellWorld::tool_pose(scene::PlanarPose& out) const {
  hal::arm::JointVector q{};
  if (!joints_(q)) return false;
  out = options_.table.to_table(options_.arm.forward(q));
  return true;
}

sim::Task CellWorld::prepare(int index, std::optional<double> region_x,
                             std::optional<double> region_y, std::optional<double> region_radius) {
  const sim::TaskGenerator generator(options_.sim.task, options_.sim.world);
  sim::Task task = generator.generate(options_.task_seed, index);
  if (region_x) task.region_x = *region_x;
  if (region_y) task.region_y = *region_y;
  if (region_radius) task.region_radius = *region_radius;
  std::lock_guard<std::mutex> lock(mutex_);
  prepared_ = task;
  world_.reset();
  last_tool_.reset();
  return task;
}

void CellWorld::lay_out() {
  scene::PlanarPose tool;
  if (!tool_pose(tool)) throw std::runtime_error("lay out: the arm's joints are not known yet");
  std::lock_guard<std::mutex> lock(mutex_);
  if (!prepared_) throw std::runtime_error("lay out: no task prepared");
  sim::Task executed = *prepared_;
  const double off = std::hypot(tool.x - executed.gripper_x, tool.y - executed.gripper_y);
  // The jaw is symmetric under a half turn: the tool may face the start yaw either way.
  const double yaw_off = std::abs(std::remainder(tool.yaw - executed.gripper_yaw, M_PI));
  if (off > kLayoutTolerance || yaw_off > kLayoutYawTolerance)
    throw std::runtime_error(
        "lay out: the tool is " + std::to_string(off) + " m and " + std::to_string(yaw_off) +
        " rad away from the task's start pose (allowed " + std::to_string(kLayoutTolerance) +
        " m, " + std::to_string(kLayoutYawTolerance) + " rad)");
  executed.gripper_x = tool.x;
  executed.gripper_y = tool.y;
  executed.gripper_yaw = tool.yaw;
  sim::Rng rng = sim::Rng::derive(options_.task_seed ^ kExecutionStream, layouts_++);
  if (options_.sim.execution.mode == sim::ExecutionMode::kPerturbed)
    executed = sim::perturb_task(executed, options_.sim.execution, rng);
  world_ = std::make_unique<sim::World>(executed, options_.sim.world);
  last_tool_ = tool;
  world_->scene_state(truth_);
  at_rest_ = true;
}

void CellWorld::clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  world_.reset();
  last_tool_.reset();
}

bool CellWorld::observe(scene::SceneState& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!world_) return false;
  if (options_.sim.execution.mode == sim::ExecutionMode::kPerturbed) {
    sim::observe_scene(truth_, options_.sim.execution, noise_, out);
  } else {
    out = truth_;
  }
  return true;
}

bool CellWorld::truth(scene::SceneState& out, bool* at_rest) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!world_) return false;
  out = truth_;
  if (at_rest != nullptr) *at_rest = at_rest_;
  return true;
}

CellWorldStats CellWorld::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void CellWorld::step_once() {
  hal::arm::JointVector q{};
  if (!joints_(q)) return;
  const scene::PlanarPose tool = options_.table.to_table(options_.arm.forward(q));
  const scene::JawCommand jaw = jaw_from_opening(q[hal::arm::index(hal::arm::Joint::kGripper)],
                                                 options_.jaw_open_m, options_.jaw_closed_m);
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.steps;
  if (!world_) return;
  const double dt = options_.sim.world.step_s;
  scene::PlanarPose rate;
  if (last_tool_) {
    rate.x = (tool.x - last_tool_->x) / dt;
    rate.y = (tool.y - last_tool_->y) / dt;
    rate.yaw = scene::wrap_angle(tool.yaw - last_tool_->yaw) / dt;
  }
  last_tool_ = tool;
  (void)world_->follow(tool, rate, jaw, 1);
  world_->scene_state(truth_);
  at_rest_ = !world_->jaw_moving() && world_->objects_at_rest();
}

void CellWorld::run() {
  sim::ensure_ode_ready_for_this_thread();
  const auto period_ns = static_cast<std::int64_t>(options_.sim.world.step_s * 1e9);
  std::int64_t due = monotonic_ns();
  while (!stop_.load()) {
    const std::int64_t now = monotonic_ns();
    if (now < due) {
      const timespec ts{static_cast<time_t>(due / 1'000'000'000),
                        static_cast<long>(due % 1'000'000'000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
      continue;
    }
    const std::int64_t behind = (now - due) / period_ns;
    if (behind >= 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.late_periods;
      if (behind > kMaxCatchUpSteps) {
        stats_.dropped_periods += static_cast<std::uint64_t>(behind - kMaxCatchUpSteps);
        due += (behind - kMaxCatchUpSteps) * period_ns;
      }
    }
    step_once();
    due += period_ns;
  }
}

}  // namespace rhp::app
