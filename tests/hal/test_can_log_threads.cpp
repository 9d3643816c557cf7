// The CAN log under two producer threads (also run under ThreadSanitizer): every frame sent and
// received on two buses, each used by its own thread, lands in one log whose stamps never
// decrease, although the threads interleave and the writer drains while they push.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>
#include <thread>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/can_log.h"

namespace rhp::hal::can {
namespace {

#if defined(RHP_SANITIZED)
constexpr int kFramesPerThread = 5000;
#else
constexpr int kFramesPerThread = 30000;
#endif

struct Counts {
  std::uint64_t sent = 0;
  std::uint64_t received = 0;
};

struct Side {
  std::atomic<std::uint64_t> sent{0};
  std::atomic<bool> done_sending{false};
};

/// Sends kFramesPerThread frames with identifier `id`, reading whatever arrives in between, then
/// reads until every frame the peer sent arrived or the bus has been quiet for a second.
void talk(CanBus& bus, std::uint32_t id, Side& me, const Side& peer, Counts& counts) {
  CanFrame in;
  for (int i = 0; i < kFramesPerThread; ++i) {
    const CanFrame out =
        make_frame(id, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)});
    if (bus.send(out) == SendStatus::kOk) ++counts.sent;
    while (bus.receive(in)) ++counts.received;
  }
  me.sent.store(counts.sent);
  me.done_sending.store(true);
  for (;;) {
    while (bus.receive(in)) ++counts.received;
    if (peer.done_sending.load() && counts.received >= peer.sent.load()) return;
    if (!bus.wait_readable(1000) && peer.done_sending.load()) return;
  }
}

TEST(CanLog, StampsNeverDecreaseAcrossRxAndTxOfTwoThreads) {
  const std::string iface = "loop:canlog-" + std::to_string(getpid());
  const std::string path = testing::TempDir() + "/rhp_can_log_threads.log";
  Counts a_counts;
  Counts b_counts;
  std::uint64_t lines = 0;
  std::uint64_t dropped = 0;
  {
    CanLogger logger(path, 1);  // drain every millisecond: many drains while both threads push
    LoggedBus a(open_bus(iface), logger);
    LoggedBus b(open_bus(iface), logger);
    Side a_side;
    Side b_side;
    std::thread ta([&] { talk(a, 0x181, a_side, b_side, a_counts); });
    std::thread tb([&] { talk(b, 0x182, b_side, a_side, b_counts); });
    ta.join();
    tb.join();
    logger.flush();
    lines = logger.lines_written();
    dropped = logger.dropped();
  }
  const std::uint64_t logged =
      a_counts.sent + a_counts.received + b_counts.sent + b_counts.received;
  EXPECT_GT(a_counts.sent, 0U);
  EXPECT_GT(b_counts.sent, 0U);
  EXPECT_GT(a_counts.received + b_counts.received, 0U);
  EXPECT_EQ(lines + dropped, logged) << "every frame is either written or counted as dropped";

  const auto entries = read_log_file(path);
  ASSERT_EQ(entries.size(), lines);
  std::uint64_t backwards = 0;
  std::uint64_t first_backwards_line = 0;
  std::uint64_t tx_a = 0;
  std::uint64_t tx_b = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    if (i > 0 && entries[i].timestamp_ns < entries[i - 1].timestamp_ns) {
      if (backwards++ == 0) first_backwards_line = i + 1;
    }
    tx_a += entries[i].frame.id == 0x181 ? 1 : 0;
    tx_b += entries[i].frame.id == 0x182 ? 1 : 0;
  }
  EXPECT_EQ(backwards, 0U) << "first at line " << first_backwards_line << " of " << path;
  // Each identifier appears once as sent and once per reception on the other bus.
  if (dropped == 0) {
    EXPECT_EQ(tx_a, a_counts.sent + b_counts.received);
    EXPECT_EQ(tx_b, b_counts.sent + a_counts.received);
  }
}

}  // namespace
}  // namespace rhp::hal::can
