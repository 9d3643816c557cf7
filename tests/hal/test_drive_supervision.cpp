// The drives supervise the master across processes: a CANopen master in a child process
// configures and enables the virtual arm's drives (in this process) over the bus, moves them, and
// is SIGKILLed. Without anyone on the bus commanding it, every drive must notice the missing
// master heartbeat (0x1016), send EMCY 0x8130 and quick stop on its own (0x6007 = 3, 0x605A = 6),
// then hold position: within master_heartbeat_timeout_ms of the master's last heartbeat, plus a
// stated margin (loopback: 25 ms of scheduling on a shared 2-core machine; vcan VM: timing is
// meaningless under emulation, the margin is one more timeout).
// Built into test_hal_can_loopback (loopback bus) and test_hal_vcan (vcan0 inside the VM).
#include <gtest/gtest.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <ctime>
#include <mutex>
#include <sstream>
#include <thread>

#include "rhp/hal/canopen/master.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"

namespace {

using namespace rhp::hal;
using namespace rhp::hal::canopen;

#ifdef RHP_VCAN_TEST
constexpr bool kVcan = true;
constexpr const char* kCellFile = RHP_TEST_DATA_DIR "/cell_vcan.yaml";
#else
constexpr bool kVcan = false;
constexpr const char* kCellFile = RHP_TEST_DATA_DIR "/cell_good.yaml";
#endif
constexpr std::int32_t kMoveCounts = 3000;  // each joint moves this far before the kill

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

can::BusSelection selection() {
  return kVcan ? can::BusSelection::kRequireReal : can::BusSelection::kAuto;
}

struct DriveView {
  std::string state;
  long position = 0;
  long velocity = 0;
};

/// Parses the virtual arm's status reply: "node N NAME: nmt X, 402 STATE, position P, velocity V,
/// target T...".
std::vector<DriveView> parse_status(const std::string& text) {
  std::vector<DriveView> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("node ", 0) != 0) continue;
    DriveView v;
    const auto s402 = line.find(", 402 ");
    const auto spos = line.find(", position ");
    const auto svel = line.find(", velocity ");
    if (s402 == std::string::npos || spos == std::string::npos || svel == std::string::npos)
      continue;
    v.state = line.substr(s402 + 6, spos - s402 - 6);
    v.position = std::stol(line.substr(spos + 11));
    v.velocity = std::stol(line.substr(svel + 11));
    out.push_back(v);
  }
  return out;
}

/// The child: a master that configures, enables, moves every joint by kMoveCounts, reports 'E'
/// on `ready_fd` and then keeps cycling (and holding) until it is killed.
[[noreturn]] void run_master_child(const CanCellConfig& config, int ready_fd) {
  try {
    auto master = CanopenMaster::open(config, selection(), nullptr, [](const std::string&) {});
    const std::int64_t period = config.sync_period_ns();
    std::int64_t next = now_ns();
    auto cycle = [&] {
      next += period;
      const timespec ts{static_cast<time_t>(next / 1'000'000'000),
                        static_cast<long>(next % 1'000'000'000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
      (void)master->cycle();
    };
    std::future<void> done = master->configure_async();
    while (done.wait_for(std::chrono::seconds(0)) != std::future_status::ready) cycle();
    done.get();
    master->command(DriveGoal::kEnabled);
    for (int i = 0; i < 1000 && !master->all_in(Cia402State::kOperationEnabled); ++i) cycle();
    if (!master->all_in(Cia402State::kOperationEnabled)) _exit(3);
    std::vector<std::int32_t> goal;
    for (std::size_t i = 0; i < master->drive_count(); ++i)
      goal.push_back(master->drive(i).position_counts + kMoveCounts);
    const int move_cycles = static_cast<int>(300'000'000 / period) + 1;  // 0.3 s
    for (int k = 0;; ++k) {
      for (std::size_t i = 0; i < goal.size(); ++i) master->set_target(i, goal[i]);
      cycle();
      if (master->faulted()) _exit(5);
      if (k == move_cycles) {
        const char c = 'E';
        if (write(ready_fd, &c, 1) != 1) _exit(6);
      }
    }
  } catch (...) {
    _exit(4);
  }
}

TEST(DriveSupervision, DrivesQuickStopAndHoldWhenTheMasterProcessIsKilled) {
  // As in the other integration tests: SCHED_FIFO when permitted (inherited by the child).
  sched_param sp{};
  sp.sched_priority = 20;
  (void)sched_setscheduler(0, SCHED_FIFO, &sp);
  CanCellConfig config = load_can_config(kCellFile);
  config.interface = kVcan ? "vcan0" : "loop:rhp-sup-" + std::to_string(getpid());
  ASSERT_EQ(config.comm_loss_reaction, abort_connection_option::kQuickStop);
  ASSERT_EQ(config.quick_stop_option_code, quick_stop_option::kRampAndHold);

  // Drives and an observer join the bus before the child exists (no threads yet: fork-safe).
  virtual_arm::VirtualArm arm(config, can::open_bus(config.interface, selection()));
  std::unique_ptr<can::CanBus> wire = can::open_bus(config.interface, selection());
  wire->set_filters({});
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(fds[0]);
    run_master_child(config, fds[1]);
  }
  close(fds[1]);

  std::atomic<bool> stop{false};
  std::thread arm_thread([&] { arm.run(stop); });
  std::mutex mutex;
  std::int64_t last_master_hb = 0;
  std::vector<std::int64_t> emcy_at(config.drives.size(), 0);
  std::thread observer([&] {
    can::CanFrame f;
    while (!stop.load()) {
      (void)wire->wait_readable(1);
      while (wire->receive(f)) {
        const std::int64_t t = now_ns();
        std::lock_guard<std::mutex> lock(mutex);
        if (const auto hb = decode_heartbeat(f); hb && hb->node == config.master_node_id)
          last_master_hb = t;
        if (const auto em = decode_emcy(f); em && em->error_code == kEmcyHeartbeatError) {
          const int i = config.drive_index(em->node);
          if (i >= 0 && emcy_at[static_cast<std::size_t>(i)] == 0)
            emcy_at[static_cast<std::size_t>(i)] = t;
        }
      }
    }
  });
  auto finish = [&] {
    stop.store(true);
    observer.join();
    arm_thread.join();
    close(fds[0]);
  };

  pollfd pfd{fds[0], POLLIN, 0};
  char c = 0;
  const bool ready = poll(&pfd, 1, kVcan ? 60'000 : 20'000) == 1 && read(fds[0], &c, 1) == 1;
  if (!ready || c != 'E') {
    kill(child, SIGKILL);
    int status = 0;
    waitpid(child, &status, 0);
    finish();
    FAIL() << "the master child did not enable and move the drives (exit status "
           << (WIFEXITED(status) ? WEXITSTATUS(status) : -1) << ")";
  }
  const std::vector<DriveView> before = parse_status(arm.execute("status"));
  ASSERT_EQ(before.size(), config.drives.size());
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(before[i].state, "operation enabled") << config.drives[i].name;
    EXPECT_NEAR(before[i].position, config.drives[i].sim.initial_counts + kMoveCounts, 50)
        << config.drives[i].name << ": the master moved the joint";
  }

  const std::int64_t killed_at = now_ns();
  ASSERT_EQ(kill(child, SIGKILL), 0);
  int status = 0;
  waitpid(child, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);

  const std::int64_t timeout_ns = std::int64_t{config.master_heartbeat_timeout_ms} * 1'000'000;
  const std::int64_t margin_ns = kVcan ? timeout_ns : 25'000'000;
  const std::int64_t give_up = killed_at + timeout_ns + margin_ns + 2'000'000'000;
  bool all_emcy = false;
  while (!all_emcy && now_ns() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    std::lock_guard<std::mutex> lock(mutex);
    all_emcy = std::all_of(emcy_at.begin(), emcy_at.end(), [](std::int64_t t) { return t != 0; });
  }
  // Quick stop active, standing still, at the position where the master left the joint.
  std::vector<DriveView> after;
  for (int i = 0; i < 200; ++i) {
    after = parse_status(arm.execute("status"));
    if (std::all_of(after.begin(), after.end(), [](const DriveView& v) {
          return v.state == "quick stop active" && v.velocity == 0;
        }))
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::vector<DriveView> later = parse_status(arm.execute("status"));
  finish();

  ASSERT_TRUE(all_emcy) << "not every drive sent EMCY 0x8130 after the master was killed";
  ASSERT_EQ(after.size(), config.drives.size());
  ASSERT_EQ(later.size(), config.drives.size());
  const std::int64_t last_hb = last_master_hb;
  ASSERT_GT(last_hb, 0) << "the observer never saw the master's heartbeat";
  // The observer stamps a frame when it reads it: a heartbeat the master sent just before the
  // kill may be read just after it (in the emulated VM, about a millisecond later). Nothing may
  // come later than that.
  const std::int64_t in_flight_ns = kVcan ? 100'000'000 : 20'000'000;
  ASSERT_LE(last_hb, killed_at + in_flight_ns)
      << "a master heartbeat " << (last_hb - killed_at) / 1000 << " us after the kill";
  for (std::size_t i = 0; i < config.drives.size(); ++i) {
    const std::string& name = config.drives[i].name;
    const double since_kill_ms = static_cast<double>(emcy_at[i] - killed_at) * 1e-6;
    const double since_hb_ms = static_cast<double>(emcy_at[i] - last_hb) * 1e-6;
    std::printf(
        "[reaction] master SIGKILLed -> %-8s EMCY 0x8130 + quick stop %6.1f ms after the kill, "
        "%6.1f ms after the last master heartbeat (timeout %d ms, bound +%.0f ms)\n",
        name.c_str(), since_kill_ms, since_hb_ms, config.master_heartbeat_timeout_ms,
        static_cast<double>(margin_ns) * 1e-6);
    EXPECT_LE(emcy_at[i] - last_hb, timeout_ns + margin_ns) << name;
    EXPECT_GE(emcy_at[i] - last_hb, timeout_ns - 5'000'000) << name << ": stopped too early";
    EXPECT_EQ(after[i].state, "quick stop active") << name;
    EXPECT_EQ(after[i].velocity, 0) << name;
    EXPECT_EQ(later[i].state, "quick stop active") << name << ": must stay there";
    EXPECT_EQ(later[i].position, after[i].position) << name << ": must hold position";
    EXPECT_NEAR(after[i].position, before[i].position, 50) << name;
  }
}

}  // namespace
