// Proof that the control cycle does not allocate: this binary replaces the global operator new
// (all forms) with a counting version. Counting is switched on for the control thread from its
// first cycle to its last, so everything the loop does in between — sleeping, statistics, the arm
// trajectory executor, encoder conversion, RT log lines — is covered.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <new>
#include <thread>
#include <vector>

#include "counting_allocator.h"
#include "rhp/hal/arm/arm_config.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"
#include "rhp/rt/arm_controller.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/rt/control_loop.h"
#include "rhp/rt/rt_log.h"

namespace rhp::rt {
namespace {

using namespace rhp::hal::arm;

constexpr std::uint64_t kCycles = 3000;

// A representative arm cycle without the CAN master: trajectory step, drive counts, a log line
// now and then, optionally one deliberate allocation.
class ArmCycle : public ControlCycle {
 public:
  ArmCycle(const ArmModel& model, ArmMotion& motion, RtLog& log)
      : model_(model), motion_(motion), log_(log) {}

  void on_start() override { std::vector<int> warm_up(16); }  // allocation allowed here

  CycleStatus on_cycle(const CycleContext& c) noexcept override {
    if (c.cycle == 0) {
      t_counting = true;
    }
    bool ok = false;
    const JointVector& q = motion_.step(c, ok);
    for (std::size_t j = 0; j < kJointCount; ++j) {
      std::int32_t counts = 0;
      if (!model_.to_counts(static_cast<Joint>(j), q[j], counts)) {
        ok = false;
      }
      targets_[j] = counts;
    }
    if (c.cycle % 100 == 0) {
      (void)log_.log(LogLevel::kInfo, "cycle {} shoulder {} rad", {double(c.cycle), q[0]});
    }
    if (!ok) {
      (void)log_.log(LogLevel::kError, "setpoint failure at cycle {}", {double(c.cycle)});
    }
    if (allocate_at == c.cycle) {
      auto* leak_check = new int(7);
      sink_ = *leak_check;
      delete leak_check;
    }
    if (c.cycle + 1 == kCycles) {
      t_counting = false;
    }
    return CycleStatus::kContinue;
  }

  std::uint64_t allocate_at = UINT64_MAX;

 private:
  const ArmModel& model_;
  ArmMotion& motion_;
  RtLog& log_;
  volatile int sink_ = 0;
  std::array<std::int32_t, kJointCount> targets_{};
};

std::uint64_t run_and_count(std::uint64_t allocate_at) {
  const ArmConfig cfg = load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml");
  RtLog log({nullptr, LogLevel::kInfo});
  log.start(1);
  ArmMotion motion(cfg.model, cfg.motion.home);
  ArmCycle cycle(cfg.model, motion, log);
  cycle.allocate_at = allocate_at;
  LoopConfig loop_cfg;
  loop_cfg.rate_hz = 2000.0;  // fast: the test checks allocation, not timing
  loop_cfg.max_cycles = kCycles;
  loop_cfg.rt.policy = RtPolicy::kOff;
  ControlLoop loop(loop_cfg, cycle);
  g_allocations.store(0);
  loop.start();
  // The planner side submits actions while the loop runs (allocation on this thread is fine).
  JointVector from = cfg.motion.home;
  std::uint64_t submitted = 0;
  for (int i = 0; i < 3; ++i) {
    const PlanarPose p = cfg.model.forward(from);
    const scene::CellAction action{{p.x + 0.01, p.y - 0.005, p.yaw + 0.1}, JawCommand::kOpen};
    const Trajectory t = plan_action(cfg.model, cfg.motion, from, action, 1.0 / loop_cfg.rate_hz);
    while (!motion.submit(t)) {
      std::this_thread::yield();
    }
    ++submitted;
    from = t.goal();
  }
  loop.join();
  log.stop();
  EXPECT_EQ(motion.completed(), submitted) << "all actions ran within the counted cycles";
  EXPECT_EQ(motion.rejected(), 0U);
  EXPECT_GT(log.written_lines() + log.dropped_lines(), 0U);
  return g_allocations.load();
}

TEST(NoAlloc, ControlLoopCyclesDoNotAllocate) {
  EXPECT_EQ(run_and_count(UINT64_MAX), 0U)
      << "allocations on the control thread during " << kCycles << " cycles";
}

TEST(NoAlloc, TheCounterSeesAnAllocationInACycle) {
  EXPECT_EQ(run_and_count(kCycles / 2), 1U);
}

// The full arm cycle — ArmController over the real CANopen master on the loopback bus, the
// virtual arm (the other side of the protocol) on its own thread — counted from the first cycle
// to on_stop. The arm is enabled, moved to home and through a Cartesian action meanwhile.
class Counting final : public ControlCycle {
 public:
  explicit Counting(ControlCycle& inner) : inner_(inner) {}
  CycleStatus on_cycle(const CycleContext& c) noexcept override {
    t_counting = true;
    return inner_.on_cycle(c);
  }
  void on_stop(StopReason r) noexcept override {
    t_counting = false;
    inner_.on_stop(r);
  }

 private:
  ControlCycle& inner_;
};

template <typename Pred>
bool wait_until(ArmController& controller, ArmSnapshot& snap, Pred done, double timeout_s = 60.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (controller.latest(snap) && done(snap)) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

TEST(NoAlloc, ArmControllerOverTheCanopenMasterDoesNotAllocate) {
  const std::string cell = config::default_config_dir() + "/cell.yaml";
  const ArmConfig arm = load_arm_config(cell);
  hal::canopen::CanCellConfig can = hal::canopen::load_can_config(cell);
  can.interface = "loop:rt-noalloc-" + std::to_string(getpid());
  // Generous supervision: this test checks allocation, not timing (it also runs under TSan).
  can.heartbeat_timeout_ms = 2000;
  can.master_heartbeat_timeout_ms = 2000;  // the drives watch the master as loosely
  can.pdo_timeout_cycles = 250;

  std::atomic<bool> stop_arm{false};
  hal::virtual_arm::VirtualArm virtual_arm(can, hal::can::open_bus(can.interface));
  std::thread arm_thread([&] { virtual_arm.run(stop_arm); });

  auto master = hal::canopen::CanopenMaster::open(can, hal::can::BusSelection::kAuto, nullptr,
                                                  [](const std::string&) {});
  ArmController controller(arm, *master);
  Counting counting(controller);
  LoopConfig loop_cfg;
  loop_cfg.rate_hz = 1e6 / can.sync_period_us;
  loop_cfg.rt.policy = RtPolicy::kOff;
  ControlLoop loop(loop_cfg, counting);
  g_allocations.store(0);
  loop.start();
  ArmSnapshot snap;
  ASSERT_TRUE(wait_until(controller, snap, [](const ArmSnapshot&) { return true; }));
  master->configure();
  ASSERT_TRUE(controller.request(ArmRequest::kEnable));
  ASSERT_TRUE(wait_until(controller, snap, [](const ArmSnapshot& s) { return s.all_enabled; }))
      << "drives did not enable";

  const double period = 1.0 / loop_cfg.rate_hz;
  const Trajectory home = plan_joint_move(arm.model, snap.setpoint, arm.motion.home, period, 0.8);
  ASSERT_TRUE(controller.submit(home));
  const PlanarPose home_pose = arm.model.forward(arm.motion.home);
  const Trajectory action =
      plan_action(arm.model, arm.motion, home.goal(),
                  scene::CellAction{{home_pose.x + 0.08, home_pose.y + 0.10, home_pose.yaw + 0.4},
                                    JawCommand::kClose},
                  period);
  ASSERT_TRUE(controller.submit(action));
  ASSERT_TRUE(wait_until(controller, snap, [&](const ArmSnapshot&) {
    return controller.motion().completed() + controller.motion().rejected() >= 2;
  })) << "motion did not finish";
  EXPECT_EQ(controller.motion().rejected(), 0U);
  // The drives follow with a lag: wait until they settle on the goal.
  EXPECT_TRUE(wait_until(controller, snap, [&](const ArmSnapshot& s) {
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (std::fabs(s.measured[j] - action.goal()[j]) > 1e-3) {
        return false;
      }
    }
    return true;
  })) << "arm did not reach the action's goal";
  EXPECT_EQ(snap.master, hal::canopen::MasterState::kOperational);
  const PlanarPose reached = arm.model.forward(snap.measured);
  EXPECT_NEAR(reached.x, home_pose.x + 0.08, 2e-3);
  EXPECT_NEAR(reached.y, home_pose.y + 0.10, 2e-3);

  ASSERT_TRUE(controller.request(ArmRequest::kDisable));
  EXPECT_TRUE(wait_until(controller, snap, [](const ArmSnapshot& s) { return !s.all_enabled; }));
  loop.request_stop();
  loop.join();
  stop_arm.store(true);
  arm_thread.join();
  EXPECT_EQ(controller.setpoint_failures(), 0U);
  EXPECT_EQ(g_allocations.load(), 0U) << "allocations on the control thread during "
                                      << loop.stats().cycles << " cycles with the CANopen master";
}

}  // namespace
}  // namespace rhp::rt
