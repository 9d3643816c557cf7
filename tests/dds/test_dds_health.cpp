// The Health topic's QoS does for a monitor what entities.cpp promises: a component that goes
// silent misses its 2 s deadline (requested_deadline_missed), one that publishes every second
// does not, and a daemon killed without a goodbye loses its liveliness within the 2 s automatic
// lease (liveliness_changed), so a monitor learns of a dead daemon from DDS alone.
// The killed publisher is dds_health_publisher (a CellBridge publishing health), a child process.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

extern char** environ;

namespace rhp::hal::dds {
namespace {

using std::chrono::milliseconds;
using testing::loopback_settings;
using testing::take_at_least;
using testing::wait_until;

constexpr int kDeadlineDomain = 201;
constexpr int kLivelinessDomain = 202;

dds_requested_deadline_missed_status_t deadline_status(const RawReader& reader) {
  dds_requested_deadline_missed_status_t status{};
  EXPECT_EQ(dds_get_requested_deadline_missed_status(reader.handle(), &status), DDS_RETCODE_OK);
  return status;
}

dds_liveliness_changed_status_t liveliness_status(const RawReader& reader) {
  dds_liveliness_changed_status_t status{};
  EXPECT_EQ(dds_get_liveliness_changed_status(reader.handle(), &status), DDS_RETCODE_OK);
  return status;
}

TEST(DdsHealth, ASilentComponentMissesItsDeadlineAndAPublishingOneDoesNot) {
  CellBridge bridge(loopback_settings(kDeadlineDomain));
  Participant monitor(loopback_settings(kDeadlineDomain));
  Subscription<HealthSample> health(monitor);
  ASSERT_TRUE(wait_until([&] { return health.reader().matched_writers() == 1; }));
  // Publishing twice a second for 3 s (more often than the daemon's once a second): no miss.
  auto last_published = std::chrono::steady_clock::now();
  for (std::int64_t stamp_ns = 1; stamp_ns <= 6; ++stamp_ns) {
    if (stamp_ns > 1) std::this_thread::sleep_for(milliseconds(500));
    ASSERT_TRUE(bridge.publish_health({"", "planner", stamp_ns, 0, HealthLevel::kOk, ""}).ok());
    last_published = std::chrono::steady_clock::now();
  }
  ASSERT_FALSE(take_at_least(health, 1, milliseconds(2000)).empty());
  EXPECT_EQ(deadline_status(health.reader()).total_count, 0U)
      << "a component publishing every 0.5 s missed its 2 s deadline";
  // Silent: the monitor is told once the deadline has passed (plus slack for a loaded machine).
  ASSERT_TRUE(wait_until([&] { return deadline_status(health.reader()).total_count >= 1; },
                         milliseconds(8000)))
      << "a silent component never missed its deadline";
  const double after_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - last_published).count();
  std::cout << "deadline missed " << after_s << " s after the last sample (deadline 2 s)\n";
  EXPECT_GE(after_s, 1.8) << "missed before the 2 s deadline had passed";
}

TEST(DdsHealth, AKilledDaemonLosesItsLivelinessWithinTheLease) {
  Participant monitor(loopback_settings(kLivelinessDomain));
  Subscription<HealthSample> health(monitor);

  std::string publisher = RHP_DDS_HEALTH_PUBLISHER;
  std::string domain = std::to_string(kLivelinessDomain);
  std::vector<char*> argv{publisher.data(), domain.data(), nullptr};
  pid_t child = 0;
  ASSERT_EQ(posix_spawn(&child, publisher.c_str(), nullptr, nullptr, argv.data(), environ), 0);
  struct Reaper {
    pid_t pid;
    ~Reaper() {
      if (pid > 0) {
        kill(pid, SIGKILL);
        waitpid(pid, nullptr, 0);
      }
    }
  } reaper{child};

  ASSERT_FALSE(take_at_least(health, 1, milliseconds(15000)).empty())
      << "the child's health never arrived";
  ASSERT_TRUE(wait_until([&] { return liveliness_status(health.reader()).alive_count == 1; },
                         milliseconds(5000)));
  // A second of steady publishing: alive all along.
  std::this_thread::sleep_for(milliseconds(1000));
  EXPECT_EQ(liveliness_status(health.reader()).alive_count, 1U);

  ASSERT_EQ(kill(child, SIGKILL), 0);  // no goodbye: no dispose, no unregister
  ASSERT_EQ(waitpid(child, nullptr, 0), child);
  reaper.pid = 0;
  const auto killed_at = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_until([&] { return liveliness_status(health.reader()).alive_count == 0; },
                         milliseconds(12000)))
      << "the killed daemon's writer still counts as alive";
  const double after_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count();
  std::cout << "liveliness lost " << after_s << " s after SIGKILL (lease 2 s)\n";
  EXPECT_LE(after_s, 6.0) << "lost long after the 2 s lease: the lease is not the one in effect";
}

}  // namespace
}  // namespace rhp::hal::dds
