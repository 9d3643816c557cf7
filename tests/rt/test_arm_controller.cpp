// ArmController::latest() gives the operator the state of the last completed cycle, however
// rarely it looks. (It used to drain a 64-deep queue that refused the newest snapshots once
// full: an operator that held the arm enabled for 10 s and then disabled it acted on the state of
// 10 s earlier.) The master runs on a loopback bus with no drives attached; its unconfigured
// state is enough to produce one snapshot per cycle.
#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

#include "rhp/config/reader.h"
#include "rhp/hal/arm/arm_config.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/rt/arm_controller.h"

namespace rhp::rt {
namespace {

TEST(ArmController, LatestIsTheLastCycleEvenAfterManyUnreadCycles) {
  const std::string cell = config::default_config_dir() + "/cell.yaml";
  const hal::arm::ArmConfig arm = hal::arm::load_arm_config(cell);
  hal::canopen::CanCellConfig can = hal::canopen::load_can_config(cell);
  can.interface = "loop:rt-latest-" + std::to_string(getpid());
  lockfree::ManualClock clock;
  auto master = hal::canopen::CanopenMaster::open(
      can, hal::can::BusSelection::kAuto, nullptr, [](const std::string&) {}, clock);
  ArmController controller(arm, *master);

  CycleContext c;
  c.period_ns = can.sync_period_ns();
  auto run_cycle = [&](std::uint64_t index) {
    c.cycle = index;
    c.period_index = index + 1;
    clock.advance(c.period_ns);
    c.deadline_ns = c.wake_ns = clock.now_ns();
    ASSERT_EQ(controller.on_cycle(c), CycleStatus::kContinue);
  };

  ArmSnapshot snap;
  EXPECT_FALSE(controller.latest(snap)) << "no cycle ran yet";
  // 2500 cycles = 10 s at 250 Hz without the operator looking.
  constexpr std::uint64_t kUnread = 2500;
  for (std::uint64_t i = 0; i < kUnread; ++i) run_cycle(i);
  ASSERT_TRUE(controller.latest(snap));
  EXPECT_EQ(snap.cycle, kUnread - 1);
  EXPECT_EQ(snap.master, hal::canopen::MasterState::kUnconfigured);
  EXPECT_FALSE(controller.latest(snap)) << "nothing new since the last read";
  EXPECT_EQ(snap.cycle, kUnread - 1);

  run_cycle(kUnread);
  ASSERT_TRUE(controller.latest(snap));
  EXPECT_EQ(snap.cycle, kUnread);
}

// The cycle observer (e.g. a session recorder's telemetry) sees every cycle, on the control
// thread, with that cycle's context and the snapshot the operator then reads.
TEST(ArmController, CycleObserverSeesEveryCycleWithItsPublishedSnapshot) {
  const std::string cell = config::default_config_dir() + "/cell.yaml";
  const hal::arm::ArmConfig arm = hal::arm::load_arm_config(cell);
  hal::canopen::CanCellConfig can = hal::canopen::load_can_config(cell);
  can.interface = "loop:rt-observer-" + std::to_string(getpid());
  lockfree::ManualClock clock;
  auto master = hal::canopen::CanopenMaster::open(
      can, hal::can::BusSelection::kAuto, nullptr, [](const std::string&) {}, clock);
  ArmController controller(arm, *master);

  struct Recorder final : CycleObserver {
    void on_cycle_end(const CycleContext& context, const ArmSnapshot& snapshot) noexcept override {
      ++calls;
      last_context = context;
      last_snapshot = snapshot;
    }
    int calls = 0;
    CycleContext last_context;
    ArmSnapshot last_snapshot;
  } observer;
  controller.set_cycle_observer(&observer);

  CycleContext c;
  c.period_ns = can.sync_period_ns();
  for (std::uint64_t i = 0; i < 10; ++i) {
    c.cycle = i;
    c.period_index = i + 1;
    clock.advance(c.period_ns);
    c.deadline_ns = clock.now_ns();
    c.wake_ns = c.deadline_ns + 1234;
    ASSERT_EQ(controller.on_cycle(c), CycleStatus::kContinue);
    EXPECT_EQ(observer.calls, static_cast<int>(i) + 1);
    EXPECT_EQ(observer.last_context.wake_ns - observer.last_context.deadline_ns, 1234);
    ArmSnapshot published;
    ASSERT_TRUE(controller.latest(published));
    EXPECT_EQ(observer.last_snapshot.cycle, published.cycle);
    EXPECT_EQ(observer.last_snapshot.cycle, i);
    EXPECT_EQ(observer.last_snapshot.master, published.master);
  }
  controller.set_cycle_observer(nullptr);
  c.cycle = 10;
  ASSERT_EQ(controller.on_cycle(c), CycleStatus::kContinue);
  EXPECT_EQ(observer.calls, 10);
}

}  // namespace
}  // namespace rhp::rt
