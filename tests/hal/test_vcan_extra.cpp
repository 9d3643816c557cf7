// vcan-only checks (inside the VM): a CAN log recorded by the master is accepted by can-utils'
// canplayer, which replays it onto vcan0, and candump sees the replayed frames.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/can_log.h"

namespace {

using namespace rhp::hal::can;

TEST(VcanCanplayer, AcceptsOurLogAndReplaysIt) {
  ASSERT_TRUE(interface_exists("vcan0")) << "vcan0 missing: this test must run inside the vcan VM";
  const std::string dir = testing::TempDir();
  const std::string log = dir + "/rhp_canplayer_in.log";
  const std::string dump = dir + "/rhp_canplayer_dump.log";
  std::size_t frames = 0;
  {
    // Record real traffic on vcan0 through the logged transport, then replay the file.
    CanLogger logger(log);
    LoggedBus bus(open_bus("vcan0", BusSelection::kRequireReal), logger);
    for (int i = 0; i < 50; ++i) {
      ASSERT_EQ(bus.send(make_frame(0x181 + (i % 5), {static_cast<std::uint8_t>(i), 0x27, 0x06})),
                SendStatus::kOk);
      ASSERT_EQ(bus.send(make_frame(0x080, {})), SendStatus::kOk);
      frames += 2;
    }
    logger.flush();
  }
  ASSERT_EQ(read_log_file(log).size(), frames);
  const std::string cmd = "candump -L -n " + std::to_string(frames) + " -T 20000 vcan0 > " + dump +
                          " & sleep 1; canplayer -I " + log + " && wait";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const auto replayed = read_log_file(dump);
  ASSERT_EQ(replayed.size(), frames);
  EXPECT_EQ(replayed[0].frame.id, 0x181U);
  EXPECT_EQ(replayed[1].frame.id, 0x080U);
  EXPECT_EQ(replayed[0].frame.data[1], 0x27);
}

}  // namespace
