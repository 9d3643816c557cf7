#pragma once
// Fakes for the executive's tests: a decision source that records requests and answers only when
// the test says so (or through an auto-answer rule), a scene source with a settable observation,
// and a single-threaded rig that runs the control side (ArmMotion on the deadline grid) and the
// executive in lockstep on a ManualClock.
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/lockfree/clock.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/rt/decision_source.h"
#include "rhp/rt/executive.h"

namespace rhp::rt::testing {

class FakeDecisionSource final : public DecisionSource {
 public:
  void request(const DecisionRequest& r) override {
    requests.push_back(r);
    if (auto_answer) ready.push_back(auto_answer(r));
  }
  bool poll(Decision& out) override {
    if (ready.empty()) return false;
    out = ready.front();
    ready.pop_front();
    return true;
  }
  /// Queues the answer to request `id` for the next poll().
  void answer(std::uint64_t id, std::vector<Candidate> ranked) {
    Decision d;
    d.request_id = id;
    d.ranked = std::move(ranked);
    ready.push_back(d);
  }

  std::vector<DecisionRequest> requests;
  std::deque<Decision> ready;
  std::function<Decision(const DecisionRequest&)> auto_answer;
};

class FakeSceneSource final : public SceneSource {
 public:
  bool latest(scene::SceneState& out) override {
    if (!available) return false;
    out = scene;
    ++reads;
    return true;
  }
  scene::SceneState scene;
  bool available = true;
  int reads = 0;
};

/// A scene whose target lies at (x, y), the region at (0.2, 0.2) with radius 5 cm.
inline scene::SceneState scene_with_target_at(double x, double y) {
  scene::SceneState s;
  s.region_x = 0.2;
  s.region_y = 0.2;
  s.region_radius = 0.05;
  scene::SceneObject target;
  target.id = 0;
  target.is_target = true;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.x = x;
  target.y = y;
  target.z = 0.025;
  s.objects.push_back(target);
  return s;
}

inline Candidate candidate(const scene::ToolAction& action, double score,
                           const scene::SceneState* predicted) {
  Candidate c;
  c.action = action;
  c.score = score;
  c.has_prediction = predicted != nullptr;
  if (predicted) c.predicted = *predicted;
  return c;
}

/// Control side and executive in lockstep: each cycle() moves virtual time to the next grid
/// deadline, runs ArmMotion::step (the control thread's work) and then Executive::step.
struct Rig {
  static constexpr std::int64_t kPeriodNs = 4'000'000;
  static constexpr double kPeriodS = 0.004;

  explicit Rig(const ExecutiveConfig& config)
      : Rig(config, hal::arm::load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml")) {}
  Rig(const ExecutiveConfig& config, const hal::arm::ArmConfig& arm_config)
      : arm(arm_config),
        motion(arm.model, arm.motion.home),
        executive(config, arm, kPeriodS, planner, scenes, motion, clock),
        t0(clock.now_ns()) {}

  void cycle() {
    ++period;
    CycleContext c;
    c.cycle = period;
    c.period_index = period;
    c.period_ns = kPeriodNs;
    c.deadline_ns = t0 + static_cast<std::int64_t>(period) * kPeriodNs;
    c.wake_ns = c.deadline_ns;
    clock.set(c.deadline_ns);
    bool ok = false;
    setpoint = motion.step(c, ok);
    executive.step();
  }
  void cycles(int n) {
    for (int i = 0; i < n; ++i) cycle();
  }
  /// Runs cycles until `done` holds, at most `limit`; returns whether it held.
  bool run_until(const std::function<bool()>& done, int limit = 5000) {
    for (int i = 0; i < limit; ++i) {
      if (done()) return true;
      cycle();
    }
    return done();
  }
  /// The trajectory the executive must plan for `action` from joint position `from`.
  [[nodiscard]] hal::arm::Trajectory plan(const hal::arm::JointVector& from,
                                          const scene::ToolAction& action) const {
    return hal::arm::plan_action(arm.model, arm.motion, from,
                                 scene::to_cell_action(arm.model.forward(from), action), kPeriodS);
  }

  hal::arm::ArmConfig arm;
  lockfree::ManualClock clock;
  FakeDecisionSource planner;
  FakeSceneSource scenes;
  ArmMotion motion;
  Executive executive;
  std::int64_t t0;
  std::uint64_t period = 0;
  hal::arm::JointVector setpoint{};
};

/// The arm of arm_good.yaml with its reach cut to `reach_max` m, so that the far corners of the
/// workspace rectangle lie beyond it (the test arm reaches all of its rectangle, and targets
/// beyond the rectangle are clamped to it, so nothing else is refused).
inline hal::arm::ArmConfig arm_with_short_reach(double reach_max) {
  hal::arm::ArmConfig a =
      hal::arm::load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml");
  hal::arm::ArmGeometry g = a.model.geometry();
  g.reach_max = reach_max;
  a.model = hal::arm::ArmModel(
      g, a.model.limits(),
      {a.model.encoder(hal::arm::Joint::kShoulder), a.model.encoder(hal::arm::Joint::kElbow),
       a.model.encoder(hal::arm::Joint::kWrist), a.model.encoder(hal::arm::Joint::kLift),
       a.model.encoder(hal::arm::Joint::kGripper)});
  return a;
}

/// The tool-frame action from the arm's home pose to the far corner (+x, +y) of its workspace.
inline scene::ToolAction to_far_corner(const hal::arm::ArmConfig& a) {
  const scene::PlanarPose home = a.model.forward(a.motion.home);
  const hal::arm::ArmGeometry& g = a.model.geometry();
  const scene::PlanarPose corner{g.workspace_x_max - 0.01, g.workspace_y_max - 0.01, home.yaw};
  const scene::PlanarPose local = scene::relative(home, corner);
  return {local.x, local.y, 0.0, scene::JawCommand::kKeep};
}

}  // namespace rhp::rt::testing
