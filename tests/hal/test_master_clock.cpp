// The master's supervision runs on the clock it is given: with a ManualClock, the cycle in which
// a lost drive is detected and the cycles that carry the master's heartbeat follow from virtual
// time alone, whatever real time passes. The drives are the virtual arm, in-process, on the
// loopback bus; they are switched off to make the TPDOs stop.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <future>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"
#include "rhp/lockfree/clock.h"

namespace rhp::hal::canopen {
namespace {

TEST(MasterClock, SupervisionTimeoutsAndHeartbeatFollowTheInjectedClock) {
  CanCellConfig config = load_can_config(RHP_TEST_DATA_DIR "/cell_good.yaml");
  config.interface = "loop:master-clock-" + std::to_string(getpid());
  config.pdo_timeout_cycles = 25;             // 100 ms at 4 ms
  config.heartbeat_timeout_ms = 1000;         // the TPDO timeout comes first
  config.master_heartbeat_ms = 20;            // every 5 cycles
  config.master_heartbeat_timeout_ms = 2000;  // the drives (on real time) stay patient
  const std::int64_t period = config.sync_period_ns();
  const std::int64_t pdo_timeout_ns = config.pdo_timeout_cycles * period;

  auto arm = std::make_unique<virtual_arm::VirtualArm>(config, can::open_bus(config.interface));
  std::atomic<bool> stop_arm{false};
  std::thread arm_thread([&] { arm->run(stop_arm); });
  lockfree::ManualClock clock(100 * lockfree::kNsPerSecond);
  auto master = CanopenMaster::open(
      config, can::BusSelection::kAuto, nullptr, [](const std::string&) {}, clock);

  // Bring-up at the pace of real time: one period of virtual time per period of real time.
  auto paced_cycle = [&] {
    std::this_thread::sleep_for(std::chrono::nanoseconds(period));
    clock.advance(period);
    return master->cycle();
  };
  std::future<void> configured = master->configure_async();
  while (configured.wait_for(std::chrono::seconds(0)) != std::future_status::ready) paced_cycle();
  configured.get();
  for (int i = 0; i < 2000 && master->state() != MasterState::kOperational; ++i) paced_cycle();
  ASSERT_EQ(master->state(), MasterState::kOperational);

  // The drives go silent. Whatever they sent before is in the master's socket after 50 ms.
  stop_arm.store(true);
  arm_thread.join();
  arm.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  clock.advance(period);
  ASSERT_FALSE(master->cycle().faulted)
      << "50 ms of real time passed, but only one period of virtual time";
  std::int64_t last_tpdo = INT64_MAX;
  for (std::size_t i = 0; i < master->drive_count(); ++i)
    last_tpdo = std::min(last_tpdo, master->drive(i).last_tpdo_ns);
  ASSERT_GT(last_tpdo, 0);

  // Back-to-back cycles (microseconds of real time each), one virtual period apart: the fault
  // comes in exactly the first cycle whose time is more than the timeout after the last TPDO.
  std::vector<std::int64_t> heartbeats;
  bool faulted = false;
  for (int j = 0; j < 100 && !faulted; ++j) {
    clock.advance(period);
    const CycleResult r = master->cycle();
    const std::int64_t now = clock.now_ns();
    const bool due = now - last_tpdo > pdo_timeout_ns;
    ASSERT_EQ(r.faulted, due) << "cycle at virtual +" << (now - last_tpdo) / 1000 << " us";
    faulted = r.faulted;
    if (r.heartbeat_sent) heartbeats.push_back(now);
  }
  ASSERT_TRUE(faulted);
  EXPECT_EQ(master->fault().cause, FaultCause::kPdoTimeout);
  EXPECT_EQ(master->fault().cycle, master->cycle_count());
  ASSERT_GE(heartbeats.size(), 4U);
  for (std::size_t k = 1; k < heartbeats.size(); ++k)
    EXPECT_EQ(heartbeats[k] - heartbeats[k - 1],
              std::int64_t{config.master_heartbeat_ms} * 1'000'000)
        << "heartbeat " << k;
}

}  // namespace
}  // namespace rhp::hal::canopen
