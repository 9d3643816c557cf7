// The in-host loopback bus: CAN-like delivery between participants, filters, error frames,
// peers leaving and joining, no frame back to the sender.
#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <unistd.h>

#include <thread>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/loopback.h"

namespace {

using namespace rhp::hal::can;

std::string unique_bus(const char* tag) {
  return std::string(tag) + "-" + std::to_string(getpid());
}

bool receive_within(CanBus& bus, CanFrame& out, int timeout_ms) {
  for (int i = 0; i < timeout_ms; ++i) {
    if (bus.receive(out)) return true;
    (void)bus.wait_readable(1);
  }
  return bus.receive(out);
}

TEST(LoopbackBus, DeliversToAllOthersNotToSender) {
  const std::string name = unique_bus("deliver");
  LoopbackBus a(name), b(name), c(name);
  EXPECT_EQ(a.name(), "loop:" + name);
  EXPECT_TRUE(a.is_loopback());
  ASSERT_EQ(a.send(make_frame(0x123, {1, 2, 3})), SendStatus::kOk);
  CanFrame f;
  ASSERT_TRUE(receive_within(b, f, 500));
  EXPECT_EQ(f.id, 0x123U);
  EXPECT_EQ(f.len, 3);
  EXPECT_EQ(f.data[2], 3);
  EXPECT_GT(f.timestamp_ns, 0);
  ASSERT_TRUE(receive_within(c, f, 500));
  EXPECT_FALSE(receive_within(a, f, 20));  // no echo to the sender
  EXPECT_EQ(a.stats().tx_frames.load(), 1U);
  EXPECT_EQ(b.stats().rx_frames.load(), 1U);
}

TEST(LoopbackBus, FiltersAndErrorFrames) {
  const std::string name = unique_bus("filter");
  LoopbackBus tx(name), rx(name);
  rx.set_filters({CanFilter{0x180, 0x780}});
  ASSERT_EQ(tx.send(make_frame(0x201, {1})), SendStatus::kOk);
  ASSERT_EQ(tx.send(make_frame(0x185, {2})), SendStatus::kOk);
  CanFrame err;
  err.error = true;
  err.id = CAN_ERR_BUSOFF;
  err.len = 8;
  ASSERT_EQ(tx.send(err), SendStatus::kOk);
  CanFrame f;
  ASSERT_TRUE(receive_within(rx, f, 500));
  EXPECT_EQ(f.id, 0x185U);  // 0x201 filtered out
  ASSERT_TRUE(receive_within(rx, f, 500));
  EXPECT_TRUE(f.error);  // error frames pass any filter
  EXPECT_EQ(rx.stats().bus_off_events.load(), 1U);
  EXPECT_FALSE(receive_within(rx, f, 20));
}

TEST(LoopbackBus, PeersJoinAndLeave) {
  const std::string name = unique_bus("peers");
  LoopbackBus a(name);
  CanFrame f;
  {
    LoopbackBus b(name);
    ASSERT_EQ(b.send(make_frame(0x1, {})), SendStatus::kOk);
    ASSERT_TRUE(receive_within(a, f, 500));
  }
  // b left: a's sends still succeed and a later participant gets them.
  EXPECT_EQ(a.send(make_frame(0x2, {})), SendStatus::kOk);
  LoopbackBus c(name);
  ASSERT_EQ(a.send(make_frame(0x3, {})), SendStatus::kOk);
  ASSERT_TRUE(receive_within(c, f, 500));
  EXPECT_EQ(f.id, 0x3U);
}

TEST(LoopbackBus, WaitReadableTimesOutWithoutSpinning) {
  LoopbackBus a(unique_bus("wait"));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(a.wait_readable(50));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(45));
}

TEST(OpenBus, FallsBackToLoopbackWithALogLineOnlyWhenInterfaceIsMissing) {
  std::string logged;
  auto bus = open_bus("rhpnosuch0", BusSelection::kAuto, [&](const std::string& l) { logged = l; });
  EXPECT_TRUE(bus->is_loopback());
  EXPECT_EQ(bus->name(), "loop:rhpnosuch0");
  EXPECT_NE(logged.find("does not exist"), std::string::npos) << logged;
  logged.clear();
  auto forced = open_bus("loop:x" + std::to_string(getpid()), BusSelection::kAuto,
                         [&](const std::string& l) { logged = l; });
  EXPECT_TRUE(forced->is_loopback());
  EXPECT_TRUE(logged.empty());  // asked for explicitly: nothing to warn about
  EXPECT_THROW((void)open_bus("rhpnosuch0", BusSelection::kRequireReal), CanError);
}

}  // namespace
