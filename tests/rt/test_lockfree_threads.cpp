// rhp::lockfree under two threads (also run under ThreadSanitizer): every element transferred in
// order and untorn through the queue; the mailbox and the triple buffer never tear a value, never
// go back to an older one, and end on the writer's last value.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/latest_mailbox.h"
#include "rhp/lockfree/spsc_queue.h"
#include "rhp/lockfree/triple_buffer.h"

namespace rhp::lockfree {
namespace {

#if defined(RHP_SANITIZED)
constexpr std::uint64_t kItems = 200'000;
#else
constexpr std::uint64_t kItems = 2'000'000;
#endif

struct Item {
  std::uint64_t seq = 0;
  std::uint64_t check = 0;  // ~seq: a torn copy breaks the relation
  std::uint64_t pad[2] = {};
};

TEST(SpscQueue, TwoThreadsTransferEveryElementInOrder) {
  auto queue = std::make_unique<SpscQueue<Item, 64>>();
  std::uint64_t push_failures = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kItems;) {
      Item item;
      item.seq = i;
      item.check = ~i;
      if (queue->try_push(item)) {
        ++i;
      } else {
        ++push_failures;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 1;
  std::uint64_t bad = 0;
  while (expected <= kItems) {
    Item item;
    if (queue->try_pop(item)) {
      if (item.seq != expected || item.check != ~expected) {
        ++bad;
      }
      expected = item.seq + 1;
    } else {
      std::this_thread::yield();
    }
  }
  producer.join();
  EXPECT_EQ(bad, 0U);
  EXPECT_EQ(expected, kItems + 1);
  EXPECT_EQ(queue->dropped(), push_failures);  // every refused push is counted
  Item rest;
  EXPECT_FALSE(queue->try_pop(rest));
}

TEST(LatestMailbox, ReaderNeverSeesATornOrOlderValueAndEndsOnTheLast) {
  LatestMailbox<Item> box;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i <= kItems; ++i) {
      Item item;
      item.seq = i;
      item.check = ~i;
      item.pad[0] = i * 3;
      item.pad[1] = i * 7;
      box.write(item);
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t reads = 0;
  std::uint64_t bad = 0;
  for (;;) {
    const bool writer_done = done.load(std::memory_order_acquire);
    Item item;
    if (box.read(item)) {
      ++reads;
      if (item.check != ~item.seq || item.pad[0] != item.seq * 3 || item.pad[1] != item.seq * 7 ||
          item.seq <= last) {
        ++bad;
      }
      last = item.seq;
    } else if (writer_done) {
      break;  // nothing new after the writer finished: `last` is its final value
    } else {
      std::this_thread::yield();
    }
  }
  writer.join();
  EXPECT_EQ(bad, 0U);
  EXPECT_EQ(last, kItems);
  EXPECT_GT(reads, 0U);
  EXPECT_EQ(box.overwritten() + reads, kItems);  // each value was either read or overwritten
}

TEST(TripleBuffer, ConcurrentWriterAndReaderNeverTear) {
  // Each value is a vector whose elements all equal its sequence number: a torn read would mix
  // two numbers. The reader must also see sequence numbers in increasing order.
  constexpr int kCount = 20000;
  constexpr std::size_t kWidth = 16;
  TripleBuffer<std::vector<int>> buffer(std::vector<int>(kWidth, 0));
  std::thread writer([&] {
    for (int i = 1; i <= kCount; ++i) {
      std::vector<int>& slot = buffer.back();
      for (int& v : slot) v = i;
      (void)buffer.publish();
    }
  });
  int last = 0;
  while (last < kCount) {
    if (!buffer.update()) {
      std::this_thread::yield();
      continue;
    }
    const std::vector<int>& value = buffer.front();
    ASSERT_EQ(value.size(), kWidth);
    for (int v : value) ASSERT_EQ(v, value[0]);
    ASSERT_GT(value[0], last);
    last = value[0];
  }
  writer.join();
  EXPECT_EQ(last, kCount);
}

TEST(ManualClock, ReadersOnOtherThreadsNeverSeeTimeGoBack) {
  ManualClock clock(0);
  std::atomic<bool> done{false};
  std::thread driver([&] {
    for (int i = 0; i < 100000; ++i) clock.advance(3);
    done.store(true, std::memory_order_release);
  });
  std::int64_t last = 0;
  std::uint64_t backwards = 0;
  while (!done.load(std::memory_order_acquire)) {
    const std::int64_t now = clock.now_ns();
    backwards += now < last ? 1 : 0;
    last = now;
  }
  driver.join();
  EXPECT_EQ(backwards, 0U);
  EXPECT_EQ(clock.now_ns(), 300000);
}

}  // namespace
}  // namespace rhp::lockfree
