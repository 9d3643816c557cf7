// The executive's costs, as inputs to its lead (executive.lead_ms): checking one candidate
// against the arm and planning its joint trajectory (hal::arm::plan_action on the control grid),
// for a short and a long step, and refusing one that leaves the workspace; and the control side's
// cost per cycle of the handoff (ArmMotion::step holding in continuous mode; one submit plus the
// cycle that takes the trajectory).
//
//   build/bin/bench_executive --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <string>

#include "rhp/config/reader.h"
#include "rhp/hal/arm/arm_config.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/scene/action.h"

namespace {

using rhp::hal::arm::ArmConfig;
using rhp::hal::arm::Trajectory;
using rhp::scene::JawCommand;
using rhp::scene::ToolAction;

constexpr double kPeriodS = 0.004;  // 250 Hz

const ArmConfig& cell_arm() {
  static const ArmConfig arm =
      rhp::hal::arm::load_arm_config(rhp::config::default_config_dir() + "/cell.yaml");
  return arm;
}

Trajectory plan(const ToolAction& action) {
  const ArmConfig& arm = cell_arm();
  const auto& home = arm.motion.home;
  return rhp::hal::arm::plan_action(arm.model, arm.motion, home,
                                    rhp::scene::to_cell_action(arm.model.forward(home), action),
                                    kPeriodS);
}

void BM_CheckCandidate(benchmark::State& state) {
  const double step_m = static_cast<double>(state.range(0)) / 100.0;
  const ToolAction action{step_m, 0.0, 0.2, JawCommand::kKeep};
  for (auto _ : state) benchmark::DoNotOptimize(plan(action));
  state.SetLabel(std::to_string(plan(action).cycle_count(kPeriodS)) + " cycles checked");
}
BENCHMARK(BM_CheckCandidate)->Arg(3)->Arg(10)->Arg(15)->Unit(benchmark::kMicrosecond);

void BM_RefuseCandidate(benchmark::State& state) {
  const ToolAction outside{1.5, 0.0, 0.0, JawCommand::kKeep};
  for (auto _ : state) {
    try {
      benchmark::DoNotOptimize(plan(outside));
    } catch (const rhp::hal::arm::MotionRefused&) {
    }
  }
}
BENCHMARK(BM_RefuseCandidate)->Unit(benchmark::kMicrosecond);

void BM_ControlCycleHolding(benchmark::State& state) {
  const ArmConfig& arm = cell_arm();
  rhp::rt::ArmMotion motion(arm.model, arm.motion.home);
  motion.set_continuous(true);
  rhp::rt::CycleContext c;
  c.period_ns = 4'000'000;
  bool ok = false;
  for (auto _ : state) {
    ++c.period_index;
    benchmark::DoNotOptimize(motion.step(c, ok));
  }
}
BENCHMARK(BM_ControlCycleHolding);

/// Both sides of one handoff, back to back on one thread: the executive's submit (a copy into the
/// SPSC queue) and the control cycle that takes the trajectory and computes its first setpoint.
void BM_HandoffRoundTrip(benchmark::State& state) {
  const ArmConfig& arm = cell_arm();
  const Trajectory hold = Trajectory::hold(arm.model, arm.motion.home);
  rhp::rt::ArmMotion motion(arm.model, arm.motion.home);
  motion.set_continuous(true);
  rhp::rt::CycleContext c;
  c.period_ns = 4'000'000;
  bool ok = false;
  for (auto _ : state) {
    benchmark::DoNotOptimize(motion.submit(hold));
    ++c.period_index;
    benchmark::DoNotOptimize(motion.step(c, ok));
  }
  state.SetLabel(std::to_string(sizeof(Trajectory)) + " B per trajectory");
}
BENCHMARK(BM_HandoffRoundTrip);

}  // namespace

BENCHMARK_MAIN();
