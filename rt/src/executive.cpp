#include "rhp/rt/executive.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "rhp/hal/arm/trajectory.h"
#include "rhp/rt/rt_setup.h"

namespace rhp::rt {

const char* to_string(TaskState state) noexcept {
  switch (state) {
    case TaskState::kIdle:
      return "idle";
    case TaskState::kRunning:
      return "running";
    case TaskState::kSucceeded:
      return "succeeded";
    case TaskState::kDropped:
      return "dropped";
    case TaskState::kTimedOut:
      return "timed-out";
    case TaskState::kNoFeasibleAction:
      return "no-feasible-action";
    case TaskState::kRejected:
      return "rejected";
    case TaskState::kStopped:
      return "stopped";
  }
  return "unknown";
}

namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("Executive: " + what);
}

}  // namespace

Executive::Executive(const ExecutiveConfig& config, const hal::arm::ArmConfig& arm,
                     double control_period_s, DecisionSource& decisions, SceneSource& scenes,
                     ArmMotion& motion, lockfree::Clock& clock)
    : config_(config),
      arm_(arm),
      period_s_(control_period_s),
      decisions_(decisions),
      scenes_(scenes),
      motion_(motion),
      clock_(clock) {
  require(config.lead_ns >= 0, "lead_ns must be >= 0, is " + std::to_string(config.lead_ns));
  require(config.replan_budget_ns > 0,
          "replan_budget_ns must be > 0, is " + std::to_string(config.replan_budget_ns));
  require(
      config.min_budget_ns > 0 && config.min_budget_ns <= config.replan_budget_ns,
      "min_budget_ns must be in (0, replan_budget_ns], is " + std::to_string(config.min_budget_ns));
  require(config.ask_ahead_budget_ns >= 0,
          "ask_ahead_budget_ns must be >= 0 (0: until lead before the action ends), is " +
              std::to_string(config.ask_ahead_budget_ns));
  require(config.poll_period_ns > 0,
          "poll_period_ns must be > 0, is " + std::to_string(config.poll_period_ns));
  require(config.max_candidates >= 1,
          "max_candidates must be >= 1, is " + std::to_string(config.max_candidates));
  require(control_period_s > 0.0, "the control period must be > 0 s");
}

Executive::~Executive() {
  request_stop();
  if (thread_.joinable()) thread_.join();
}

void Executive::start_task(const hal::arm::JointVector& held, int actions_before) {
  plan_from_ = held;
  actions_before_ = actions_before;
  submitted_.store(0, std::memory_order_relaxed);
  completed_base_ = motion_.completed();
  rejected_base_ = motion_.rejected();
  started_base_ = motion_.started();
  misses_seen_ = motion_.planner_misses();
  awaiting_ = Awaiting::kNothing;
  asked_ahead_for_ = 0;
  refused_in_a_row_ = 0;
  stop_task_requested_.store(false, std::memory_order_relaxed);
  state_.store(TaskState::kRunning, std::memory_order_release);
}

void Executive::finish(TaskState state) {
  motion_.set_continuous(false);
  awaiting_ = Awaiting::kNothing;
  state_.store(state, std::memory_order_release);
}

void Executive::step() {
  if (state_.load(std::memory_order_acquire) != TaskState::kRunning) return;
  if (stop_task_requested_.exchange(false, std::memory_order_acq_rel)) {
    finish(TaskState::kStopped);
    return;
  }
  const std::int64_t now = clock_.now_ns();
  // Ends before starts: a trajectory counted as ended here has been counted as started too, so
  // `started >= completed` holds for what this pass sees, whatever the control thread does.
  const std::uint64_t completed = motion_.completed() - completed_base_;
  const std::uint64_t rejected = motion_.rejected() - rejected_base_;
  const std::uint64_t started = motion_.started() - started_base_;
  const std::uint64_t misses = motion_.planner_misses();

  if (misses != misses_seen_) {
    planner_misses_.fetch_add(misses - misses_seen_, std::memory_order_relaxed);
    misses_seen_ = misses;
    // The boundary passed without a successor: the predicted root is history; its decision,
    // when it comes, is ignored, and the next request comes from the actual scene.
    if (awaiting_ == Awaiting::kAskAhead) awaiting_ = Awaiting::kNothing;
  }

  if (decisions_.poll(decision_)) {
    if (awaiting_ == Awaiting::kNothing || decision_.request_id != awaited_id_) {
      stale_decisions_.fetch_add(1, std::memory_order_relaxed);
    } else {
      const Awaiting kind = awaiting_;
      awaiting_ = Awaiting::kNothing;
      take_decision(decision_);
      if (kind == Awaiting::kActual) {
        const bool handed_over = submitted_.load(std::memory_order_relaxed) > completed + rejected;
        refused_in_a_row_ = handed_over ? 0 : refused_in_a_row_ + 1;
        if (refused_in_a_row_ >= kMaxRefusedDecisions) {
          finish(TaskState::kNoFeasibleAction);
          return;
        }
      }
    }
  }
  if (awaiting_ != Awaiting::kNothing) return;
  if (rejected > 0) {
    // Only a trajectory whose start is not the held setpoint is rejected: the executive's idea of
    // where the arm is, is wrong (another producer moved it?). The arm holds; do not guess.
    finish(TaskState::kRejected);
    return;
  }

  const std::uint64_t submitted = submitted_.load(std::memory_order_relaxed);
  if (completed + rejected >= submitted) {
    // Everything handed over has ended: the arm holds at the goal of the last trajectory (the
    // k-th started trajectory is the k-th handed over: none was rejected).
    if (started > 0) plan_from_ = handed(started).goal;
    request_from_actual(started, now);
    return;
  }
  const bool executing = started > completed;
  const bool queued = submitted > started + rejected;
  if (executing && !queued && asked_ahead_for_ != started) request_ask_ahead(started, now);
}

void Executive::request_from_actual(std::uint64_t executed, std::int64_t now_ns) {
  if (!scenes_.latest(observed_)) return;  // no observation yet: ask on a later pass
  const int actions = actions_before_ + static_cast<int>(executed);
  switch (scene::judge_scene(observed_, actions, config_.rules)) {
    case scene::Outcome::kSuccess:
      finish(TaskState::kSucceeded);
      return;
    case scene::Outcome::kDropped:
      finish(TaskState::kDropped);
      return;
    case scene::Outcome::kTimeout:
      finish(TaskState::kTimedOut);
      return;
    case scene::Outcome::kRunning:
      break;
  }
  motion_.set_continuous(true);
  DecisionRequest request;
  request.id = next_request_id_++;
  request.root = observed_;
  request.actions_taken = actions;
  request.deadline_ns = now_ns + config_.replan_budget_ns;
  decisions_.request(request);
  awaited_id_ = request.id;
  awaiting_ = Awaiting::kActual;
  replan_requests_.fetch_add(1, std::memory_order_relaxed);
}

std::int64_t ask_ahead_deadline_ns(const ExecutiveConfig& config, std::int64_t action_ends_ns,
                                   std::int64_t now_ns) noexcept {
  std::int64_t due_ns = action_ends_ns - config.lead_ns;
  if (config.ask_ahead_budget_ns > 0)
    due_ns = std::min(due_ns, now_ns + config.ask_ahead_budget_ns);
  return std::max(due_ns, now_ns + config.min_budget_ns);
}

void Executive::request_ask_ahead(std::uint64_t executing, std::int64_t now_ns) {
  asked_ahead_for_ = executing;
  const Handed& h = handed(executing);
  const int actions = actions_before_ + static_cast<int>(executing);
  if (!h.has_prediction ||
      scene::judge_scene(h.predicted, actions, config_.rules) != scene::Outcome::kRunning) {
    // Nothing to ask ahead from, or the planner expects the task to end with this action: stop
    // at the boundary on purpose (not a planner miss) and judge the actual scene there.
    motion_.set_continuous(false);
    return;
  }
  // The executing trajectory's sample 0 was due at last_start_ns(); its last setpoint comes
  // `cycles` periods later. Nothing is queued behind it, so the stamp is this trajectory's.
  const std::int64_t ends_ns =
      motion_.last_start_ns() + static_cast<std::int64_t>(h.cycles) * motion_.period_ns();
  DecisionRequest request;
  request.id = next_request_id_++;
  request.root = h.predicted;
  request.actions_taken = actions;
  request.deadline_ns = ask_ahead_deadline_ns(config_, ends_ns, now_ns);
  // The newest observation is the scene as the executing action began (it started moments
  // ago): the source may re-root on it. Only when it holds the predicted scene's objects.
  if (scenes_.latest(observed_start_) && scene::same_objects(observed_start_, h.predicted)) {
    request.has_observed_start = true;
    request.observed_start = observed_start_;
    request.executing = h.action;
  }
  decisions_.request(request);
  awaited_id_ = request.id;
  awaiting_ = Awaiting::kAskAhead;
  plan_from_ = h.goal;
  ask_ahead_requests_.fetch_add(1, std::memory_order_relaxed);
}

bool Executive::plan_candidate(const scene::PlanarPose& tool_in_cell,
                               const scene::ToolAction& tool_action,
                               hal::arm::Trajectory& out) const {
  scene::CellAction action = scene::to_cell_action(tool_in_cell, tool_action);
  // As the planner's model does (sim/world.h), a target beyond the workspace is clamped to it:
  // the model executes such an action to the edge, so the arm does too.
  const hal::arm::ArmGeometry& g = arm_.model.geometry();
  constexpr double kInside = 1e-4;  // m: the edge itself fails the arm's strict check
  action.target.x =
      std::clamp(action.target.x, g.workspace_x_min + kInside, g.workspace_x_max - kInside);
  action.target.y =
      std::clamp(action.target.y, g.workspace_y_min + kInside, g.workspace_y_max - kInside);
  // The parallel jaw is symmetric under a half turn: if the turn the planner chose would take
  // the wrist out of its range, the same jaw orientation the other way round serves.
  const double turn = scene::wrap_angle(action.target.yaw - tool_in_cell.yaw);  // as the arm turns
  for (const double yaw : {action.target.yaw, action.target.yaw - std::copysign(M_PI, turn)}) {
    action.target.yaw = yaw;
    try {
      out = hal::arm::plan_action(arm_.model, arm_.motion, plan_from_, action, period_s_);
      return true;
    } catch (const hal::arm::MotionRefused&) {
    }
  }
  return false;
}

void Executive::take_decision(const Decision& decision) {
  decisions_taken_.fetch_add(1, std::memory_order_relaxed);
  if (decision.deadline_missed) late_decisions_.fetch_add(1, std::memory_order_relaxed);
  // The arm is position-controlled: at the start of this action the tool is where the previous
  // trajectory ends, so the tool-frame action is composed with that pose (cell frame).
  const scene::PlanarPose tool_in_cell = arm_.model.forward(plan_from_);
  const std::size_t n =
      std::min(decision.ranked.size(), static_cast<std::size_t>(config_.max_candidates));
  for (std::size_t i = 0; i < n; ++i) {
    const Candidate& candidate = decision.ranked[i];
    hal::arm::Trajectory trajectory;
    if (!plan_candidate(tool_in_cell, candidate.action, trajectory)) {
      candidates_refused_.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (!motion_.submit(trajectory)) {
      handoff_full_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    if (i > 0) fallbacks_.fetch_add(1, std::memory_order_relaxed);
    const std::uint64_t number = submitted_.load(std::memory_order_relaxed) + 1;
    Handed& h = handed(number);
    h.goal = trajectory.goal();
    h.cycles = trajectory.cycle_count(period_s_);
    h.has_prediction = candidate.has_prediction;
    h.action = candidate.action;
    if (candidate.has_prediction) h.predicted = candidate.predicted;
    plan_from_ = trajectory.goal();
    submitted_.store(number, std::memory_order_relaxed);
    return;
  }
  decisions_refused_.fetch_add(1, std::memory_order_relaxed);
}

void Executive::start() {
  if (thread_.joinable()) throw std::logic_error("Executive::start: already running");
  stop_requested_.store(false, std::memory_order_relaxed);
  error_ = nullptr;
  thread_ = std::thread([this] {
    try {
      if (!config_.cpus.empty()) {
        const RtStepResult placed = set_thread_cpus(config_.cpus);
        if (!placed.ok) throw RtSetupError("executive thread: " + placed.message);
      }
      std::int64_t next = clock_.now_ns();
      while (!stop_requested_.load(std::memory_order_relaxed)) {
        step();
        next = std::max(next + config_.poll_period_ns, clock_.now_ns());
        clock_.sleep_until_ns(next);
      }
    } catch (...) {
      error_ = std::current_exception();
    }
  });
}

void Executive::join() {
  if (thread_.joinable()) thread_.join();
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

ExecutiveStats Executive::stats() const noexcept {
  ExecutiveStats s;
  s.ask_ahead_requests = ask_ahead_requests_.load(std::memory_order_relaxed);
  s.replan_requests = replan_requests_.load(std::memory_order_relaxed);
  s.decisions = decisions_taken_.load(std::memory_order_relaxed);
  s.stale_decisions = stale_decisions_.load(std::memory_order_relaxed);
  s.late_decisions = late_decisions_.load(std::memory_order_relaxed);
  s.candidates_refused = candidates_refused_.load(std::memory_order_relaxed);
  s.fallbacks = fallbacks_.load(std::memory_order_relaxed);
  s.decisions_refused = decisions_refused_.load(std::memory_order_relaxed);
  s.trajectories_submitted = submitted_.load(std::memory_order_relaxed);
  s.handoff_full = handoff_full_.load(std::memory_order_relaxed);
  s.planner_misses = planner_misses_.load(std::memory_order_relaxed);
  s.state = state_.load(std::memory_order_acquire);
  return s;
}

}  // namespace rhp::rt
