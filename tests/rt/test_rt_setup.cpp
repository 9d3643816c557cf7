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

namespace rhp::rt {
namespace {

KernelPreemptionReport classify(const std::string& realtime, const std::string& debugfs,
                                const std::string& cmdline, const std::string& config,
                                const std::string& uname_version) {
  return classify_kernel_preemption({realtime, debugfs, cmdline, config, uname_version});
}

TEST(KernelPreemption, TheMostTellingSourceDecides) {
  const std::string dynamic_none = "CONFIG_PREEMPT_NONE=y\nCONFIG_PREEMPT_DYNAMIC=y\n";
  const std::string uname_dynamic = "#1 SMP PREEMPT_DYNAMIC Debian 6.1.0";
  // PREEMPT_RT says so itself.
  KernelPreemptionReport r = classify("1\n", "", "", dynamic_none, uname_dynamic);
  EXPECT_EQ(r.model, KernelPreemption::kRealtime);
  EXPECT_TRUE(r.preemptible());
  // The dynamic model in force, from debugfs, over the boot parameter and the build's default.
  r = classify("0\n", "none voluntary (full) lazy\n", "preempt=none", dynamic_none, uname_dynamic);
  EXPECT_EQ(r.model, KernelPreemption::kFull);
  EXPECT_EQ(r.source, "/sys/kernel/debug/sched/preempt");
  // Without debugfs: the boot parameter of a dynamic kernel...
  r = classify("", "", "quiet preempt=voluntary ro", dynamic_none, uname_dynamic);
  EXPECT_EQ(r.model, KernelPreemption::kVoluntary);
  EXPECT_FALSE(r.preemptible());
  EXPECT_NE(r.message().find("preempt=full"), std::string::npos) << r.message();
  // ...then the build's default: none, as on a PREEMPT_DYNAMIC kernel built with PREEMPT_NONE.
  r = classify("", "", "quiet", dynamic_none, uname_dynamic);
  EXPECT_EQ(r.model, KernelPreemption::kNone);
  EXPECT_EQ(r.source, "/proc/config.gz CONFIG_PREEMPT_NONE=y");
  // A boot parameter means nothing to a kernel that is not dynamic.
  r = classify("", "", "preempt=full", "CONFIG_PREEMPT_VOLUNTARY=y\n", "#1 SMP");
  EXPECT_EQ(r.model, KernelPreemption::kVoluntary);
  // Whole lines only: CONFIG_PREEMPT_BUILD=y is not CONFIG_PREEMPT=y.
  r = classify("", "", "", "CONFIG_PREEMPT_BUILD=y\nCONFIG_PREEMPT_NONE=y\n", "#1 SMP");
  EXPECT_EQ(r.model, KernelPreemption::kNone);
  r = classify("", "", "", "CONFIG_PREEMPT_BUILD=y\nCONFIG_PREEMPT=y\n", "#1 SMP PREEMPT");
  EXPECT_EQ(r.model, KernelPreemption::kFull);
  // uname alone: PREEMPT (full), PREEMPT_RT, or nothing telling.
  EXPECT_EQ(classify("", "", "", "", "#1 SMP PREEMPT Tue").model, KernelPreemption::kFull);
  EXPECT_EQ(classify("", "", "", "", "#1 SMP PREEMPT_RT Tue").model, KernelPreemption::kRealtime);
  r = classify("", "", "", "", uname_dynamic);
  EXPECT_EQ(r.model, KernelPreemption::kUnknown);
  EXPECT_FALSE(r.preemptible());
  EXPECT_EQ(classify("", "", "", "", "").model, KernelPreemption::kUnknown);
}

TEST(KernelPreemption, TheRunningKernelIsClassifiedWithItsSource) {
  const KernelPreemptionReport r = kernel_preemption();
  // Every kernel shows its version; the report names what it read unless nothing was readable.
  EXPECT_FALSE(r.source.empty()) << r.message();
  EXPECT_EQ(r.message().rfind("kernel preemption: ", 0), 0U);
}

}  // namespace
}  // namespace rhp::rt
