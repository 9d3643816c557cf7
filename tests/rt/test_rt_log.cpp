// The RT log: a writer thread drains what the RT thread logged, in order, none lost silently;
// a full queue drops and counts instead of blocking; stamps come from the injected clock.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <thread>

#include "rhp/lockfree/clock.h"
#include "rhp/rt/rt_log.h"

namespace rhp::rt {
namespace {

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
  ASSERT_NE(std::fgets(line, sizeof(line), text), nullptr);
  EXPECT_NE(std::string(line).find("time stamps:"), std::string::npos) << "header: " << line;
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

TEST(RtLog, StampsComeFromTheInjectedClockAndAHeaderGivesTheWallOffset) {
  std::FILE* text = std::tmpfile();
  ASSERT_NE(text, nullptr);
  lockfree::ManualClock clock(7 * lockfree::kNsPerSecond);
  RtLog log({text, LogLevel::kInfo}, clock);
  ASSERT_TRUE(log.log(LogLevel::kInfo, "first"));
  clock.advance(1'500'000);
  ASSERT_TRUE(log.log(LogLevel::kInfo, "second"));
  EXPECT_EQ(log.drain(), 2U);
  std::rewind(text);
  char line[256];
  ASSERT_NE(std::fgets(line, sizeof(line), text), nullptr);
  EXPECT_NE(std::string(line).find("wall = stamp + "), std::string::npos) << line;
  EXPECT_NE(std::string(line).find("virtual time"), std::string::npos) << line;
  ASSERT_NE(std::fgets(line, sizeof(line), text), nullptr);
  EXPECT_EQ(std::string(line), "[7.000000] [rt] [info] first\n");
  ASSERT_NE(std::fgets(line, sizeof(line), text), nullptr);
  EXPECT_EQ(std::string(line), "[7.001500] [rt] [info] second\n");
  std::fclose(text);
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
