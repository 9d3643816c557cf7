// SPSC queue and RT log under two threads: order, no loss, no torn elements; full queue drops and
// counts instead of blocking.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <thread>

#include "rhp/rt/rt_log.h"
#include "rhp/rt/spsc_queue.h"

namespace rhp::rt {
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
  Item rest;
  EXPECT_FALSE(queue->try_pop(rest));
}

TEST(SpscQueue, FullQueueRefusesAndEmptyQueueReturnsFalse) {
  SpscQueue<int, 4> q;
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(q.try_push(i));
  }
  EXPECT_FALSE(q.try_push(99));
  EXPECT_EQ(q.size_approx(), 4U);
  int v = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(q.try_pop(v));
}

TEST(RtLog, WriterThreadWritesEveryLineFromTheProducerInOrder) {
  std::FILE* text = std::tmpfile();
  ASSERT_NE(text, nullptr);
  constexpr int kLines = 20000;
  {
    RtLog log({text, LogLevel::kInfo});
    log.start(1);
    std::thread rt([&] {
      for (int i = 0; i < kLines; ++i) {
        while (!log.log(LogLevel::kWarn, "cycle {} late by {} us", {double(i), 12.5})) {
          std::this_thread::yield();
        }
      }
      (void)log.log(LogLevel::kDebug, "below the level: not queued");
    });
    rt.join();
    log.stop();
    EXPECT_EQ(log.written_lines(), static_cast<std::uint64_t>(kLines));
    // Failed attempts of the retrying producer are counted as drops; none may be lost silently.
  }
  std::rewind(text);
  char line[256];
  int n = 0;
  int out_of_order = 0;
  while (std::fgets(line, sizeof(line), text) != nullptr) {
    const std::string expected = "[warn] cycle " + std::to_string(n) + " late by 12.5 us\n";
    const std::string got = line;
    if (got.size() < expected.size() ||
        got.compare(got.size() - expected.size(), expected.size(), expected) != 0) {
      ++out_of_order;
    }
    ++n;
  }
  EXPECT_EQ(n, kLines);
  EXPECT_EQ(out_of_order, 0);
  std::fclose(text);
}

TEST(RtLog, FullQueueDropsAndCounts) {
  RtLog log({nullptr, LogLevel::kInfo});  // writer not started: nothing drains
  std::uint64_t accepted = 0;
  for (std::size_t i = 0; i < RtLog::kLineCapacity + 10; ++i) {
    accepted += log.log(LogLevel::kInfo, "x") ? 1 : 0;
  }
  EXPECT_EQ(accepted, RtLog::kLineCapacity);
  EXPECT_EQ(log.dropped_lines(), 10U);
  EXPECT_EQ(log.drain(), RtLog::kLineCapacity);
}

TEST(RtLog, FormatSubstitutesArgumentsAndKeepsExtraBraces) {
  LogRecord r;
  r.format = "a {} b {} c {}";
  r.args = {1.5, -2.0, 0, 0};
  r.arg_count = 2;
  char out[64];
  format_log_line(r, out, sizeof(out));
  EXPECT_STREQ(out, "a 1.5 b -2 c {}");
  char tiny[6];
  format_log_line(r, tiny, sizeof(tiny));
  EXPECT_STREQ(tiny, "a 1.5");
}

}  // namespace
}  // namespace rhp::rt
