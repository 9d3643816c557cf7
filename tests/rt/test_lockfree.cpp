// rhp::lockfree on one thread: the contracts of each primitive (FIFO, refusal when full and the
// drop count; newest wins; the triple buffer's ownership hand-over) and of the clocks.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>

#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/latest_mailbox.h"
#include "rhp/lockfree/spsc_queue.h"
#include "rhp/lockfree/triple_buffer.h"

namespace rhp::lockfree {
namespace {

TEST(SpscQueue, FifoRefusesTheNewestWhenFullAndCountsIt) {
  SpscQueue<int, 4> q;
  int v = -1;
  EXPECT_FALSE(q.try_pop(v));
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(q.try_push(i));
  }
  EXPECT_FALSE(q.try_push(99));
  EXPECT_FALSE(q.try_push(100));
  EXPECT_EQ(q.dropped(), 2U);
  EXPECT_EQ(q.size_approx(), 4U);
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, i);  // the oldest are kept, in order
  }
  EXPECT_FALSE(q.try_pop(v));
  EXPECT_EQ(v, 3);  // a failed pop leaves `out` alone
  // Indices keep counting past the capacity: the slots are reused in order.
  for (int round = 0; round < 3; ++round) {
    EXPECT_TRUE(q.try_push(10 + round));
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, 10 + round);
  }
  EXPECT_EQ(q.size_approx(), 0U);
}

TEST(LatestMailbox, ReaderGetsTheNewestValueOnceAndOverwritesAreCounted) {
  LatestMailbox<int> box(-1);
  int v = 0;
  EXPECT_FALSE(box.read(v));
  EXPECT_EQ(v, 0);
  for (int i = 1; i <= 100; ++i) box.write(i);  // a queue of any depth < 100 would lose 100
  ASSERT_TRUE(box.read(v));
  EXPECT_EQ(v, 100);
  EXPECT_EQ(box.overwritten(), 99U);
  EXPECT_FALSE(box.read(v));  // nothing new
  EXPECT_EQ(v, 100);
  box.write(101);
  ASSERT_TRUE(box.read(v));
  EXPECT_EQ(v, 101);
  EXPECT_EQ(box.overwritten(), 99U);
}

TEST(TripleBuffer, ReaderSeesNewestValueAndWriterLearnsOfOverwrites) {
  TripleBuffer<int> buffer(-1);
  EXPECT_FALSE(buffer.update());
  EXPECT_EQ(buffer.front(), -1);
  buffer.back() = 1;
  EXPECT_FALSE(buffer.publish());
  EXPECT_TRUE(buffer.has_fresh());
  buffer.back() = 2;
  EXPECT_TRUE(buffer.publish());  // 1 was never read
  EXPECT_TRUE(buffer.update());
  EXPECT_FALSE(buffer.has_fresh());
  EXPECT_EQ(buffer.front(), 2);
  EXPECT_FALSE(buffer.update());
  EXPECT_EQ(buffer.front(), 2);
  buffer.back() = 3;
  EXPECT_FALSE(buffer.publish());
  EXPECT_TRUE(buffer.update());
  EXPECT_EQ(buffer.front(), 3);
}

TEST(TripleBuffer, WriterAndReaderNeverHoldTheSameSlot) {
  TripleBuffer<int> buffer(0);
  for (int i = 1; i <= 50; ++i) {
    buffer.back() = i;
    (void)buffer.publish();
    EXPECT_NE(&buffer.back(), &buffer.front()) << "after publish " << i;
    if (i % 3 == 0) {
      ASSERT_TRUE(buffer.update());
      EXPECT_EQ(buffer.front(), i);
      EXPECT_NE(&buffer.back(), &buffer.front()) << "after update " << i;
    }
  }
}

TEST(ManualClock, MovesOnlyForwardAndSleepingJumpsToTheDeadline) {
  ManualClock clock(5 * kNsPerSecond);
  EXPECT_EQ(clock.now_ns(), 5 * kNsPerSecond);
  clock.advance(250);
  EXPECT_EQ(clock.now_ns(), 5 * kNsPerSecond + 250);
  clock.advance(-1000);  // ignored: time never goes back
  clock.set(kNsPerSecond);
  EXPECT_EQ(clock.now_ns(), 5 * kNsPerSecond + 250);
  clock.sleep_until_ns(6 * kNsPerSecond);
  EXPECT_EQ(clock.now_ns(), 6 * kNsPerSecond);
  clock.sleep_until_ns(kNsPerSecond);  // a passed deadline returns at once
  EXPECT_EQ(clock.now_ns(), 6 * kNsPerSecond);
}

TEST(MonotonicClock, SleepsToAnAbsoluteDeadlineAndConvertsTimespecs) {
  MonotonicClock& clock = monotonic_clock();
  EXPECT_EQ(&clock, &monotonic_clock());  // one process-wide instance
  const std::int64_t deadline = clock.now_ns() + 2'000'000;
  clock.sleep_until_ns(deadline);
  EXPECT_GE(clock.now_ns(), deadline);
  const timespec ts = to_timespec(3 * kNsPerSecond + 17);
  EXPECT_EQ(ts.tv_sec, 3);
  EXPECT_EQ(ts.tv_nsec, 17);
  EXPECT_EQ(to_ns(ts), 3 * kNsPerSecond + 17);
}

TEST(WallClockOffset, MapsMonotonicStampsToWallTime) {
  const std::int64_t offset = wall_minus_monotonic_ns();
  const std::int64_t direct = realtime_now_ns() - monotonic_now_ns();
  // Both are the same quantity measured moments apart; a second covers any preemption between
  // the reads (only a wall-clock step in between could break this).
  EXPECT_LT(std::llabs(offset - direct), kNsPerSecond);
  EXPECT_GT(offset, 0);  // wall time (since 1970) is far ahead of time since boot
}

}  // namespace
}  // namespace rhp::lockfree
