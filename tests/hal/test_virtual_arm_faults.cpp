// The virtual arm's fault injection as the master sees it, in-process on the loopback bus: after
// `clear` the bus is healthy at once. Frames a `delay` injection still held back are stale; were
// they delivered after `clear`, the master would read old drive states as new ones (a drive
// leaving "operation enabled" it never left).
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <future>
#include <memory>
#include <string>
#include <thread>

#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"

namespace rhp::hal::canopen {
namespace {

class VirtualArmFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    config_ = load_can_config(RHP_TEST_DATA_DIR "/cell_good.yaml");
    config_.interface = "loop:virtual-arm-faults-" + std::to_string(getpid());
    // Patient supervision: these tests look at frames, not at the master's fault reaction.
    config_.pdo_timeout_cycles = 500;
    config_.heartbeat_timeout_ms = 5000;
    config_.master_heartbeat_timeout_ms = 5000;
    arm_ = std::make_unique<virtual_arm::VirtualArm>(config_, can::open_bus(config_.interface));
    arm_thread_ = std::thread([this] { arm_->run(stop_arm_); });
    master_ =
        CanopenMaster::open(config_, can::BusSelection::kAuto, nullptr, [](const std::string&) {});
    std::future<void> configured = master_->configure_async();
    while (configured.wait_for(std::chrono::seconds(0)) != std::future_status::ready) paced();
    configured.get();
    for (int i = 0; i < 2000 && master_->state() != MasterState::kOperational; ++i) paced();
    ASSERT_EQ(master_->state(), MasterState::kOperational);
  }
  void TearDown() override {
    stop_arm_.store(true);
    if (arm_thread_.joinable()) arm_thread_.join();
  }
  /// One master cycle, one sync period of real time after the last.
  void paced() {
    std::this_thread::sleep_for(std::chrono::nanoseconds(config_.sync_period_ns()));
    (void)master_->cycle();
  }

  CanCellConfig config_;
  std::unique_ptr<virtual_arm::VirtualArm> arm_;
  std::atomic<bool> stop_arm_{false};
  std::thread arm_thread_;
  std::unique_ptr<CanopenMaster> master_;
};

TEST_F(VirtualArmFaults, ClearDiscardsTheFramesADelayStillHolds) {
  const int delay_ms = 300;
  const int period_ms = config_.sync_period_us / 1000;
  ASSERT_EQ(arm_->execute("delay 1 " + std::to_string(delay_ms)).rfind("ok", 0), 0U);
  // Half the delay: the drive answers every SYNC, and every answer is held back.
  for (int i = 0; i < delay_ms / (2 * period_ms); ++i) paced();
  const std::uint64_t delayed_before = master_->drive(0).tpdo_count;
  const std::uint64_t undelayed_before = master_->drive(1).tpdo_count;
  ASSERT_EQ(arm_->execute("clear").rfind("ok", 0), 0U);
  // A whole delay later the delayed drive has sent one TPDO per SYNC since the clear, as the
  // drive that was never delayed has; none of the held ones arrived.
  const int cycles_after = 2 * delay_ms / period_ms;
  for (int i = 0; i < cycles_after; ++i) paced();
  const std::uint64_t delayed = master_->drive(0).tpdo_count - delayed_before;
  const std::uint64_t undelayed = master_->drive(1).tpdo_count - undelayed_before;
  EXPECT_GT(undelayed, static_cast<std::uint64_t>(cycles_after / 2)) << "the drives went quiet";
  EXPECT_GT(delayed + 2, undelayed) << "the delayed drive stayed quiet after the clear";
  EXPECT_LE(delayed, undelayed + 2) << "TPDOs held back before the clear were delivered after it";
}

}  // namespace
}  // namespace rhp::hal::canopen
