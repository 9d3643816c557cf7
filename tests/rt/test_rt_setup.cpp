// RT settings: parsing with refusals, warn-and-continue vs enforce.
#include <gtest/gtest.h>
#include <malloc.h>

#include <cstdlib>

#include "rhp/config/reader.h"
#include "rhp/rt/rt_setup.h"

namespace rhp::rt {
namespace {

TEST(RtSettings, ParsesTheArmFixture) {
  const auto arm =
      config::Reader::load_file(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml").section("arm");
  const RtSettings s = read_rt_settings(arm.section("rt"));
  EXPECT_EQ(s.policy, RtPolicy::kWarn);
  EXPECT_TRUE(s.lock_memory);
  EXPECT_EQ(s.fifo_priority, 80);
  EXPECT_EQ(s.cpu, 1);
  EXPECT_EQ(s.prefault_stack_bytes, 256U * 1024U);
}

TEST(RtSettings, BadPolicyIsRefusedWithKeyAndValue) {
  const auto arm = config::Reader::load_file(std::string(RHP_TEST_DATA_DIR) + "/bad_rt_policy.yaml")
                       .section("arm");
  try {
    (void)read_rt_settings(arm.section("rt"));
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("arm.rt.policy"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("always"), std::string::npos) << e.what();
  }
}

TEST(RtSetup, ImpossibleRequestWarnsUnderWarnAndThrowsUnderEnforce) {
  RtSettings s;
  s.lock_memory = false;
  s.fifo_priority = 0;
  s.cpu = 1000;  // no such CPU on any test machine
  s.policy = RtPolicy::kWarn;
  const RtSetupReport report = apply_rt_settings(s);
  EXPECT_FALSE(report.all_ok());
  EXPECT_NE(report.summary().find("FAILED: pinning to CPU 1000"), std::string::npos)
      << report.summary();
  s.policy = RtPolicy::kEnforce;
  EXPECT_THROW((void)apply_rt_settings(s), RtSetupError);
  s.policy = RtPolicy::kOff;
  EXPECT_TRUE(apply_rt_settings(s).all_ok());
}

// glibc's heap policy; a sanitizer build replaces glibc's allocator, so there is nothing to test.
#if !defined(RHP_SANITIZED)
TEST(RtSetup, LockingMemoryKeepsLargeBlocksOnTheHeap) {
  (void)lock_memory();  // the heap policy holds even where mlockall is not permitted
  const std::size_t before = mallinfo2().hblks;
  void* big = std::malloc(64u << 20);  // far above glibc's default mmap threshold (128 KiB)
  ASSERT_NE(big, nullptr);
  EXPECT_EQ(mallinfo2().hblks, before) << "a 64 MiB block came from mmap";
  std::free(big);
}
#endif

}  // namespace
}  // namespace rhp::rt
