#include <gtest/gtest.h>

#include "rhp/hal/canopen/bus_load.h"

namespace rhp::hal::canopen {
namespace {

TEST(BusLoad, WorstCaseFrameBitsWithStuffing) {
  EXPECT_EQ(can_frame_bits_worst_case(0), 55);   // SYNC
  EXPECT_EQ(can_frame_bits_worst_case(6), 115);  // controlword + target position
  EXPECT_EQ(can_frame_bits_worst_case(8), 135);  // ~0.13 ms at 1 Mbit/s
  EXPECT_THROW((void)can_frame_bits_worst_case(9), std::invalid_argument);
}

TEST(BusLoad, FiveDrivesAt250HzFitAMegabitBus) {
  const BusLoad load = check_bus_load({1e6, 250.0, 5, 0, {8}, {8}, 0.6, 0.0});
  EXPECT_DOUBLE_EQ(load.bits_per_cycle, 55 + 5 * (135 + 135));
  EXPECT_NEAR(load.share, 1405.0 / 4000.0, 1e-12);
  EXPECT_TRUE(load.ok);
}

TEST(BusLoad, RefusedWithTheComputedNumbers) {
  try {
    (void)check_bus_load({1e6, 1000.0, 5, 0, {8}, {8}, 0.6, 0.0});
    FAIL() << "1 kHz with five drives at 1 Mbit/s needs 140% of the bus";
  } catch (const BusLoadError& e) {
    const std::string what = e.what();
    for (const char* part : {"refused", "140.5%", "1000 kbit/s", "1000 Hz", "1405 bit", "1405.0 us",
                             "1000.0 us", "limit 60%", "5 drives"}) {
      EXPECT_NE(what.find(part), std::string::npos) << part << " not in: " << what;
    }
  }
  // 500 kbit/s at 250 Hz: 70.25% > 60%.
  EXPECT_THROW((void)check_bus_load({5e5, 250.0, 5, 0, {8}, {8}, 0.6, 0.0}), BusLoadError);
  // Fewer drives make 1 kHz possible: 55 + 2*270 = 595 bit = 59.5%.
  EXPECT_TRUE(compute_bus_load({1e6, 1000.0, 2, 0, {8}, {8}, 0.6, 0.0}).ok);
}

TEST(BusLoad, ThisProjectsMasterLayoutWithHeartbeats) {
  // RPDO1 6 B (115 bit), TPDO1 6 B (115 bit), TPDO2 4 B (95 bit); heartbeat 1 B (65 bit) every
  // 20 ms = every 5th cycle at 250 Hz.
  const BusLoad load = compute_bus_load(master_bus_load_input(1e6, 250.0, 5, 20.0, 0.6));
  EXPECT_EQ(load.drive_bits, 115 + 115 + 95);
  EXPECT_DOUBLE_EQ(load.heartbeat_bits, 5 * 65 / 5.0);
  EXPECT_DOUBLE_EQ(load.bits_per_cycle, 55 + 5 * 325 + 65);
  EXPECT_TRUE(load.ok);
  EXPECT_NE(load.message.find("RPDO 115 + TPDO 115 + TPDO 95 bit"), std::string::npos)
      << load.message;
  EXPECT_NE(load.message.find("heartbeats 65.0 bit"), std::string::npos) << load.message;
  // The same layout at 1 kHz: 55 + 1625 + 16.25 = 1696 bit per 1000 us -> refused.
  EXPECT_FALSE(compute_bus_load(master_bus_load_input(1e6, 1000.0, 5, 20.0, 0.6)).ok);
}

}  // namespace
}  // namespace rhp::hal::canopen
