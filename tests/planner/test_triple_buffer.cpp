// The wait-free triple buffer behind the planner thread's mailboxes.
#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "rhp/sim/triple_buffer.h"

namespace rhp::sim {
namespace {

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
  EXPECT_EQ(buffer.front(), 2);
  EXPECT_FALSE(buffer.update());
  EXPECT_EQ(buffer.front(), 2);
  buffer.back() = 3;
  EXPECT_FALSE(buffer.publish());
  EXPECT_TRUE(buffer.update());
  EXPECT_EQ(buffer.front(), 3);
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

}  // namespace
}  // namespace rhp::sim
