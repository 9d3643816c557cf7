// `rhp rt-bench`: the control loop against the virtual arm under load, with cyclictest beside it.
//
//   rhp rt-bench --rate 250 --seconds 60 --json out/rt_bench_250.json
//
// One run: `rhp virtual-arm` as a separate process (SCHED_FIFO below the loop if permitted; the
// report says which scheduling it really got) on the loopback
// bus (or --iface vcan0 where the kernel has CAN), the CANopen master and the arm controller on
// the ControlLoop thread (SCHED_FIFO, mlockall, CPU affinity from arm.rt), the arm configured,
// enabled, homed and then streaming straight-line moves; once moving, stress-ng loads every core
// and cyclictest measures the machine's own wake-up latency floor at the same period and
// priority, on the other core. Statistics cover exactly that loaded window.
//
// Prints wake-up latency p50/p99/max of the loop and of cyclictest and their ratios, overruns,
// periods skipped, compute time and CPU time per cycle. Judge the loop by ratio_p99 (goal <= 1.5)
// and overruns (goal 0 at 250 Hz): single absolute times on shared machines mean little.
// A run in which the CANopen master faulted is not a measurement: the window ends at the fault,
// the report says "INVALID RUN" with the cause, the JSON has "valid": false, and the exit code
// is 3. Loop figures only count from runs without faults.
//
// With --record DIR the run also measures what session recording costs the loop: the loaded
// window is cut into phases of --phase-seconds, alternately without and with recording into the
// session DIR (every cycle's wake-up latency and arm state from the control thread into the
// telemetry stream, a synthetic 30 Hz scene stream from another thread; the CAN log into the
// session throughout). The loop's wake-up p99 is taken per phase, and the medians over the
// phases of each kind and their ratio (with / without, goal <= 1.1) are reported.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "rhp/app/agents.h"
#include "rhp/app/arm_session.h"
#include "rhp/app/child_process.h"
#include "rhp/app/command.h"
#include "rhp/app/daemon_config.h"
#include "rhp/app/planner_decision_source.h"
#include "rhp/config/reader.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/heuristic/learned/model_info.h"
#include "rhp/recording/session_recorder.h"
#include "rhp/rt/cycle_telemetry.h"
#include "rhp/rt/rt_setup.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

extern char** environ;

namespace {

using rhp::app::ChildOptions;
using rhp::app::ChildProcess;

struct BenchOptions {
  double rate_hz = 250.0;
  double seconds = 10.0;
  std::string json;
  std::string config;
  std::string iface;
  bool stress = true;
  bool planner = false;             // the RHP planner searching back to back beside the loop
  int cyclictest_cpu = -2;          // -2: "the other core"; -1: no affinity
  std::vector<std::string> inject;  // passed to the virtual arm: "<ms>:<command>"
  std::string record;               // session directory: phases without/with recording
  double phase_seconds = 2.0;
};

/// cyclictest --histfile: "<us> <count>" lines per bucket, then "# ..." summary lines.
struct CyclictestResult {
  std::uint64_t samples = 0;
  std::uint64_t overflows = 0;
  double p50_us = 0;
  double p99_us = 0;
  double max_us = 0;
  bool ok = false;
};

CyclictestResult parse_cyclictest_histogram(const std::string& path) {
  CyclictestResult r;
  std::ifstream in(path);
  std::map<long, std::uint64_t> buckets;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) {
      continue;
    }
    if (line[0] == '#') {
      long value = 0;
      if (std::sscanf(line.c_str(), "# Max Latencies: %ld", &value) == 1) {
        r.max_us = static_cast<double>(value);
      } else if (std::sscanf(line.c_str(), "# Histogram Overflows: %ld", &value) == 1) {
        r.overflows = static_cast<std::uint64_t>(value);
      }
      continue;
    }
    long us = 0;
    unsigned long long count = 0;
    if (std::sscanf(line.c_str(), "%ld %llu", &us, &count) == 2 && count > 0) {
      buckets[us] += count;
      r.samples += count;
    }
  }
  const std::uint64_t total = r.samples + r.overflows;
  if (total == 0) {
    return r;
  }
  auto quantile = [&](double q) {
    const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
    std::uint64_t seen = 0;
    for (const auto& [us, count] : buckets) {
      seen += count;
      if (seen >= rank) {
        // Bucket us holds latencies in [us, us+1) microseconds: report its upper edge, like the
        // loop's histogram.
        return static_cast<double>(us + 1);
      }
    }
    return r.max_us;  // in the overflow
  };
  r.p50_us = quantile(0.5);
  r.p99_us = quantile(0.99);
  r.ok = true;
  return r;
}

/// "SCHED_FIFO 70", "SCHED_OTHER", ... of a running process.
std::string scheduling_of(pid_t pid) {
  const int policy = sched_getscheduler(pid);
  sched_param sp{};
  if (policy < 0 || sched_getparam(pid, &sp) != 0)
    return std::string("unknown (") + std::strerror(errno) + ")";
  switch (policy) {
    case SCHED_FIFO:
      return "SCHED_FIFO " + std::to_string(sp.sched_priority);
    case SCHED_RR:
      return "SCHED_RR " + std::to_string(sp.sched_priority);
    case SCHED_OTHER:
      return "SCHED_OTHER";
    default:
      return "policy " + std::to_string(policy);
  }
}

/// The RHP planner as rhpd runs it (the cell's heuristic, action space, N, H, planner threads
/// and replan budget), searching back to back from a generated task's first scene, with its
/// threads on `cpus` (off the loop's core): the load under which the loop must keep its wake-up
/// latency.
class PlannerLoad {
 public:
  PlannerLoad(const std::string& cell, std::vector<int> cpus)
      : cell_(cell), cpus_(std::move(cpus)), thread_([this] { run(); }) {}
  ~PlannerLoad() {
    stop_.store(true);
    thread_.join();
  }
  PlannerLoad(const PlannerLoad&) = delete;
  PlannerLoad& operator=(const PlannerLoad&) = delete;
  [[nodiscard]] std::uint64_t decisions() const { return decisions_.load(); }
  [[nodiscard]] std::string error() const {
    std::lock_guard<std::mutex> lock(error_mutex_);
    return error_;
  }

 private:
  void run() {
    using namespace rhp;
    try {
      if (!cpus_.empty()) {
        const rt::RtStepResult placed = rt::set_thread_cpus(cpus_);
        if (!placed.ok) throw std::runtime_error("planner load: " + placed.message);
      }
      const app::DaemonSettings settings = app::load_daemon_settings(cell_);
      app::PlannerServiceOptions po;
      sim::apply_cell_gripper(po.sim, cell_);
      po.space = sim::parse_action_space_kind(settings.planner.action_space);
      po.planner.rollouts = settings.planner.rollouts;
      po.planner.horizon = settings.planner.horizon;
      po.planner.threads = settings.executive.planner.threads;
      app::PlannerDecisionSource source(
          app::make_heuristic(settings.planner.heuristic, po.sim, po.space), po);
      const sim::TaskGenerator generator(po.sim.task, po.sim.world);
      const sim::World world(generator.generate(1, 0), po.sim.world);
      rt::DecisionRequest request;
      request.root = world.scene_state();
      rt::Decision decision;
      const lockfree::Clock& clock = lockfree::monotonic_clock();
      while (!stop_.load()) {
        ++request.id;
        request.deadline_ns = clock.now_ns() + settings.executive.executive.replan_budget_ns;
        source.request(request);
        while (!stop_.load() && !source.poll(decision))
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        decisions_.fetch_add(1);
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(error_mutex_);
      error_ = e.what();
    }
  }

  std::string cell_;
  std::vector<int> cpus_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> decisions_{0};
  mutable std::mutex error_mutex_;
  std::string error_;
  std::thread thread_;
};

/// Per-phase wake-up latency of the loop and, in recording phases, every cycle's telemetry into
/// the session, on the control thread (rt::CycleObserver: no allocation, no lock).
class PhasedTelemetry final : public rhp::rt::CycleObserver {
 public:
  PhasedTelemetry(std::size_t phases, rhp::recording::SessionRecorder::Producer& producer)
      : producer_(producer), latency_(phases) {}

  void on_cycle_end(const rhp::rt::CycleContext& context,
                    const rhp::rt::ArmSnapshot& snapshot) noexcept override {
    const int phase = phase_.load(std::memory_order_relaxed);
    if (phase < 0 || static_cast<std::size_t>(phase) >= latency_.size()) return;
    const std::int64_t latency_ns = context.wake_ns - context.deadline_ns;
    latency_[static_cast<std::size_t>(phase)].record(latency_ns);
    if (!recording_.load(std::memory_order_relaxed)) return;
    char text[rhp::rt::kCycleTelemetryBytes];
    const std::size_t n = rhp::rt::format_cycle_telemetry(context, snapshot, text, sizeof text);
    if (n > 0) {
      (void)producer_.try_record(rhp::recording::Stream::kTelemetry,
                                 rhp::recording::kTelemetryCycleType, std::string_view(text, n));
    }
  }

  /// Operator thread: which phase the cycles belong to, and whether it records.
  void enter_phase(int phase, bool recording) noexcept {
    recording_.store(recording, std::memory_order_relaxed);
    phase_.store(phase, std::memory_order_relaxed);
  }
  void end() noexcept { enter_phase(-1, false); }
  /// After the loop stopped.
  [[nodiscard]] const rhp::rt::Histogram& latency(std::size_t phase) const {
    return latency_[phase];
  }
  [[nodiscard]] std::size_t phases() const noexcept { return latency_.size(); }

 private:
  rhp::recording::SessionRecorder::Producer& producer_;
  std::vector<rhp::rt::Histogram> latency_;  // one per phase, allocated before the loop starts
  std::atomic<int> phase_{-1};
  std::atomic<bool> recording_{false};
};

/// A synthetic perceived scene at 30 Hz (ten objects, about 1 KB of JSON) into the session's
/// scene stream while `recording` is set: the load of a perception thread beside the loop.
class SceneStream {
 public:
  /// The thread runs on `cpus` (empty: anywhere), off the loop's core like a perception thread.
  SceneStream(rhp::recording::SessionRecorder::Producer& producer,
              const std::atomic<bool>& recording, std::vector<int> cpus)
      : producer_(producer),
        recording_(recording),
        cpus_(std::move(cpus)),
        thread_([this] { run(); }) {}
  ~SceneStream() {
    stop_.store(true);
    thread_.join();
  }
  SceneStream(const SceneStream&) = delete;
  SceneStream& operator=(const SceneStream&) = delete;
  [[nodiscard]] std::uint64_t frames() const { return frames_.load(); }

 private:
  void run() {
    if (!cpus_.empty()) {
      const rhp::rt::RtStepResult placed = rhp::rt::set_thread_cpus(cpus_);
      if (!placed.ok) std::cerr << "rhp.rt-bench: scene stream: " << placed.message << "\n";
    }
    const rhp::lockfree::Clock& clock = rhp::lockfree::monotonic_clock();
    std::int64_t next_ns = clock.now_ns();
    for (std::uint64_t frame = 0; !stop_.load(); ++frame) {
      next_ns += 1'000'000'000 / 30;
      std::this_thread::sleep_for(std::chrono::nanoseconds(next_ns - clock.now_ns()));
      if (!recording_.load()) continue;
      nlohmann::json scene;
      scene["frame"] = frame;
      scene["t_ns"] = clock.now_ns();
      nlohmann::json objects = nlohmann::json::array();
      for (int i = 0; i < 10; ++i) {
        const double phase = 0.01 * static_cast<double>(frame) + i;
        objects.push_back({{"id", i},
                           {"shape", i % 2 == 0 ? "box" : "cylinder"},
                           {"x", 0.4 + 0.05 * std::cos(phase)},
                           {"y", 0.1 * i - 0.5},
                           {"yaw", std::sin(phase)},
                           {"size", {0.04, 0.04, 0.06}}});
      }
      scene["objects"] = objects;
      if (producer_.try_record(rhp::recording::Stream::kScene, rhp::recording::kSceneStateType,
                               scene.dump())) {
        frames_.fetch_add(1);
      }
    }
  }

  rhp::recording::SessionRecorder::Producer& producer_;
  const std::atomic<bool>& recording_;
  std::vector<int> cpus_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> frames_{0};
  std::thread thread_;
};

double median_of(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const std::size_t mid = values.size() / 2;
  return values.size() % 2 == 1 ? values[mid] : 0.5 * (values[mid - 1] + values[mid]);
}

std::string self_exe() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) {
    throw std::runtime_error("cannot resolve /proc/self/exe");
  }
  buf[n] = '\0';
  return buf;
}

int run_bench(const BenchOptions& o) {
  using namespace rhp;
  const int ncpu = static_cast<int>(std::max(1L, sysconf(_SC_NPROCESSORS_ONLN)));
  const std::string iface = o.iface.empty() ? "loop:rtbench-" + std::to_string(getpid()) : o.iface;
  const std::string tmp = "/tmp/rhp-rtbench-" + std::to_string(getpid());
  const std::string hist_path = tmp + "-cyclictest.hist";
  const auto period_us = static_cast<long>(std::llround(1e6 / o.rate_hz));

  const rt::RtSettings rt_settings = rt::read_rt_settings(
      config::Reader::load_file(o.config).section("arm").optional_section("rt"));
  // The virtual arm first, so it is listening when the master boots the drives. The drives are
  // real-time too (they supervise the master's heartbeat and answer every SYNC): SCHED_FIFO just
  // below the loop, set by the virtual arm itself so that a refusal only costs the priority.
  const int arm_priority = std::max(1, rt_settings.fifo_priority - 10);
  std::vector<std::string> arm_args{self_exe(),        "virtual-arm",
                                    "--iface",         iface,
                                    "--config",        o.config,
                                    "--seconds",       std::to_string(o.seconds + 30.0),
                                    "--fifo-priority", std::to_string(arm_priority)};
  for (const std::string& spec : o.inject) {
    arm_args.push_back("--inject");
    arm_args.push_back(spec);
  }
  ChildProcess arm(arm_args, {"", false, arm_priority});
  int other_cpu = -1;
  if (ncpu > 1) {
    other_cpu = (std::max(0, rt_settings.cpu) + 1) % ncpu;
    // The drives are external hardware on a robot: keep their emulation off the loop's core.
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(other_cpu, &set);
    if (sched_setaffinity(arm.pid(), sizeof(set), &set) != 0) {
      std::cerr << "rhp.rt-bench: warning: cannot pin the virtual arm to CPU " << other_cpu << ": "
                << std::strerror(errno) << "\n";
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::string arm_sched = scheduling_of(arm.pid());
  for (int i = 0; i < 20 && arm_sched.rfind("SCHED_FIFO", 0) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // it may still set it itself
    arm_sched = scheduling_of(arm.pid());
  }
  const bool arm_fifo = arm_sched.rfind("SCHED_FIFO", 0) == 0;
  std::cerr << "rhp.rt-bench: virtual arm (the drives) runs at " << arm_sched
            << (arm_fifo ? ""
                         : " -- SCHED_FIFO was not permitted; the drives' timing competes "
                           "with the load")
            << "\n";

  // The session (if recording) first: the CAN log goes into it, written from the start.
  std::unique_ptr<recording::SessionRecorder> recorder;
  std::unique_ptr<PhasedTelemetry> phased;
  recording::SessionRecorder::Producer* scene_producer = nullptr;
  std::atomic<bool> scene_recording{false};
  if (!o.record.empty()) {
    recording::RecorderOptions ro;
    ro.directory = o.record;
    std::ifstream config_file(o.config);
    std::stringstream config_text;
    config_text << config_file.rdbuf();
    ro.info.config_text = config_text.str();
    ro.info.software_version = heuristic::source_revision();
    ro.info.can_log = true;
    if (other_cpu >= 0) ro.writer_cpus = {other_cpu};  // as rhpd would: off the loop's core
    recorder = std::make_unique<recording::SessionRecorder>(ro);
    const auto phases =
        static_cast<std::size_t>(std::max(2.0, std::floor(o.seconds / o.phase_seconds)));
    phased =
        std::make_unique<PhasedTelemetry>(phases, recorder->add_producer({"control", 640, 1024}));
    scene_producer = &recorder->add_producer({"scene", 8192, 64});
  }

  app::ArmSessionOptions so;
  so.config_path = o.config;
  if (recorder) so.can_log_path = recorder->can_log_path();
  so.iface = iface;
  so.rate_hz = o.rate_hz;
  so.allow_overload_on_loopback = true;
  so.log = [](const std::string& line) { std::cerr << "rhp.rt-bench: " << line << "\n"; };
  app::ArmSession session(so);
  std::cerr << "rhp.rt-bench: " << session.bus_load().message << "\n";
  if (phased) session.controller().set_cycle_observer(phased.get());
  session.start();
  session.enable(5.0);
  session.home(0.8, 120.0);

  // Motion for the whole window: a back-and-forth of straight-line moves with turns.
  const hal::arm::PlanarPose base = session.arm_config().model.forward(session.snapshot().setpoint);
  const scene::CellAction moves[] = {
      {{base.x + 0.15, base.y + 0.25, base.yaw + 0.6}, scene::JawCommand::kClose},
      {{base.x - 0.15, base.y + 0.35, base.yaw - 0.4}, scene::JawCommand::kOpen},
      {{base.x, base.y, base.yaw}, scene::JawCommand::kKeep},
  };
  std::size_t next_move = 0;
  const auto& motion = session.controller().motion();
  const std::uint64_t done_before = motion.completed() + motion.rejected();  // the homing move
  std::uint64_t planned = 0;
  auto keep_moving = [&] {
    // Keep two actions queued/running so the loop always streams a trajectory.
    while (done_before + planned < motion.completed() + motion.rejected() + 2) {
      (void)session.submit(moves[next_move]);
      next_move = (next_move + 1) % 3;
      ++planned;
    }
  };
  keep_moving();

  // Load and the reference measurement, started together; the loop's window starts now too.
  std::unique_ptr<ChildProcess> stress;
  if (o.stress) {
    stress = std::make_unique<ChildProcess>(
        std::vector<std::string>{"stress-ng", "--cpu", std::to_string(ncpu), "--timeout",
                                 std::to_string(static_cast<int>(std::ceil(o.seconds)) + 2) + "s",
                                 "--quiet"},
        ChildOptions{"/dev/null", false, 0});
  }
  std::unique_ptr<PlannerLoad> planner;
  if (o.planner) {
    std::vector<int> cpus = rhp::app::load_daemon_settings(o.config).executive.planner.cpus;
    if (cpus.empty() && other_cpu >= 0) cpus = {other_cpu};
    planner = std::make_unique<PlannerLoad>(o.config, cpus);
  }
  int ct_cpu = o.cyclictest_cpu;
  if (ct_cpu == -2) {
    ct_cpu = other_cpu;
  }
  std::vector<std::string> ct_args{"cyclictest",
                                   "-m",
                                   "-q",
                                   "-t",
                                   "1",
                                   "-p",
                                   std::to_string(std::max(1, rt_settings.fifo_priority)),
                                   "-i",
                                   std::to_string(period_us),
                                   "-D",
                                   std::to_string(static_cast<int>(std::ceil(o.seconds))),
                                   "-h",
                                   "20000",
                                   "--histfile=" + hist_path};
  if (ct_cpu >= 0) {
    ct_args.push_back("-a");
    ct_args.push_back(std::to_string(ct_cpu));
  }
  ChildProcess cyclictest(ct_args, {"/dev/null", false, 0});
  session.loop().request_stats_reset();
  const auto window_start = std::chrono::steady_clock::now();
  std::unique_ptr<SceneStream> scene_stream;
  if (phased) {
    phased->enter_phase(0, false);
    scene_stream = std::make_unique<SceneStream>(
        *scene_producer, scene_recording,
        other_cpu >= 0 ? std::vector<int>{other_cpu} : std::vector<int>{});
  }
  // Phase k runs without recording for even k, with it for odd k.
  auto update_phase = [&] {
    if (!phased) return;
    const double elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - window_start).count();
    const int phase = std::min(static_cast<int>(phased->phases()) - 1,
                               static_cast<int>(elapsed_s / o.phase_seconds));
    phased->enter_phase(phase, phase % 2 == 1);
    scene_recording.store(phase % 2 == 1);
  };

  // A fault ends the window: what follows is a stopped arm, not the loop under test.
  bool faulted = false;
  hal::canopen::FaultInfo fault;
  std::string run_error;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.seconds);
  while (std::chrono::steady_clock::now() < end) {
    try {
      update_phase();
      keep_moving();
      const rt::ArmSnapshot snap = session.snapshot(1.0);
      if (snap.master == hal::canopen::MasterState::kFaulted ||
          session.master().faulted_any_thread()) {
        faulted = true;
        fault = snap.fault;
        break;
      }
    } catch (const std::exception& e) {
      run_error = e.what();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const rt::ArmSnapshot last = session.snapshot(1.0);
  if (!faulted && (last.master == hal::canopen::MasterState::kFaulted ||
                   session.master().faulted_any_thread())) {
    faulted = true;
    fault = last.fault;
  }
  if (faulted && fault.cause == hal::canopen::FaultCause::kNone) fault = last.fault;
  const bool valid = !faulted && run_error.empty();
  std::string invalid_reason;
  if (faulted) {
    invalid_reason =
        std::string("the CANopen master faulted: ") + hal::canopen::to_string(fault.cause) +
        (fault.drive >= 0 &&
                 static_cast<std::size_t>(fault.drive) < session.can_config().drives.size()
             ? " (drive " +
                   session.can_config().drives[static_cast<std::size_t>(fault.drive)].name + ")"
             : std::string()) +
        ", code " + std::to_string(fault.code) + ", cycle " + std::to_string(fault.cycle);
  } else if (!run_error.empty()) {
    invalid_reason = "the run stopped: " + run_error;
  }
  const std::uint64_t motions_done = motion.completed() - done_before;
  const std::uint64_t motions_rejected = motion.rejected();
  const std::uint64_t setpoint_failures = session.controller().setpoint_failures();
  if (phased) {
    phased->end();
    scene_recording.store(false);
  }
  const rt::LoopStats& s = session.stop();
  const int ct_status = cyclictest.wait();
  const std::uint64_t planner_decisions = planner ? planner->decisions() : 0;
  const std::string planner_error = planner ? planner->error() : std::string();
  planner.reset();
  if (!planner_error.empty()) std::cerr << "rhp.rt-bench: " << planner_error << "\n";
  if (stress) {
    stress->terminate();
  }
  arm.terminate();
  const CyclictestResult ct = parse_cyclictest_histogram(hist_path);
  std::remove(hist_path.c_str());

  auto us = [](std::int64_t ns) { return static_cast<double>(ns) / 1000.0; };
  const double loop_p50 = us(s.wake_latency.quantile_ns(0.5));
  const double loop_p99 = us(s.wake_latency.quantile_ns(0.99));
  const double loop_max = us(s.wake_latency.max_ns());
  const double ratio_p99 = ct.ok && ct.p99_us > 0 ? loop_p99 / ct.p99_us : std::nan("");
  const double ratio_p50 = ct.ok && ct.p50_us > 0 ? loop_p50 / ct.p50_us : std::nan("");
  const double ratio_max = ct.ok && ct.max_us > 0 ? loop_max / ct.max_us : std::nan("");

  const rhp::rt::KernelPreemptionReport preemption = rhp::rt::kernel_preemption();
  char text[2048];
  std::snprintf(
      text, sizeof text,
      "rt-bench %.0f Hz, %.0f s, %s bus %s, stress-ng --cpu %d: %s, cyclictest on CPU %d\n"
      "  wake-up latency   p50 %8.1f us   p99 %8.1f us   max %8.1f us   (%llu cycles)\n"
      "  cyclictest        p50 %8.1f us   p99 %8.1f us   max %8.1f us   (%llu samples, exit %d)\n"
      "  ratio loop/cyclictest  p50 %.2f   p99 %.2f   max %.2f\n"
      "  overruns %llu, periods skipped %llu (largest burst %llu)\n"
      "  compute p50 %.1f us  p99 %.1f us  max %.1f us;  CPU time %.1f us per cycle\n"
      "  master %s, fault %s; %llu moves completed, %llu rejected; %llu setpoint failures\n"
      "  planner beside the loop: %s (%llu decisions)\n",
      o.rate_hz, o.seconds, session.loopback() ? "loopback" : "SocketCAN", iface.c_str(), ncpu,
      o.stress ? "on" : "off", ct_cpu, loop_p50, loop_p99, loop_max,
      static_cast<unsigned long long>(s.cycles), ct.p50_us, ct.p99_us, ct.max_us,
      static_cast<unsigned long long>(ct.samples + ct.overflows), ct_status, ratio_p50, ratio_p99,
      ratio_max, static_cast<unsigned long long>(s.overruns),
      static_cast<unsigned long long>(s.periods_skipped),
      static_cast<unsigned long long>(s.max_skip_burst), us(s.compute.quantile_ns(0.5)),
      us(s.compute.quantile_ns(0.99)), us(s.compute.max_ns()), s.cpu_ns_per_cycle() / 1000.0,
      hal::canopen::to_string(last.master),
      last.fault.cause == hal::canopen::FaultCause::kNone
          ? "none"
          : hal::canopen::to_string(last.fault.cause),
      static_cast<unsigned long long>(motions_done),
      static_cast<unsigned long long>(motions_rejected),
      static_cast<unsigned long long>(setpoint_failures), o.planner ? "on" : "off",
      static_cast<unsigned long long>(planner_decisions));
  std::cout << text << "  virtual arm (drives): " << arm_sched << "\n"
            << "  " << session.bus_load().message << "\n"
            << "  " << preemption.message() << "\n"
            << "  rt setup: " << s.rt_report.summary();
  nlohmann::json record_json;
  if (phased) {
    const std::uint64_t scene_frames = scene_stream->frames();
    scene_stream.reset();
    recorder->stop();
    std::vector<double> off_p99;
    std::vector<double> on_p99;
    std::string off_text;
    std::string on_text;
    for (std::size_t k = 0; k < phased->phases(); ++k) {
      if (phased->latency(k).count() == 0) continue;
      const double p99 = us(phased->latency(k).quantile_ns(0.99));
      char one[32];
      std::snprintf(one, sizeof one, " %.1f", p99);
      (k % 2 == 1 ? on_p99 : off_p99).push_back(p99);
      (k % 2 == 1 ? on_text : off_text) += one;
    }
    const double off_median = median_of(off_p99);
    const double on_median = median_of(on_p99);
    const double ratio = off_median > 0 ? on_median / off_median : std::nan("");
    const recording::RecorderStatus status = recorder->status();
    char summary[1024];
    std::snprintf(
        summary, sizeof summary,
        "  recording: %zu phases of %.1f s alternating without/with; wake-up p99 median "
        "without %.1f us, with %.1f us: ratio with/without %.3f (goal <= 1.1)\n"
        "  per-phase p99 (us): without%s; with%s\n"
        "  session %s: %llu telemetry records, %llu scene records (%llu produced), %llu dropped, "
        "%s\n",
        phased->phases(), o.phase_seconds, off_median, on_median, ratio, off_text.c_str(),
        on_text.c_str(), o.record.c_str(),
        static_cast<unsigned long long>(recorder->records_written(recording::Stream::kTelemetry)),
        static_cast<unsigned long long>(recorder->records_written(recording::Stream::kScene)),
        static_cast<unsigned long long>(scene_frames),
        static_cast<unsigned long long>(recorder->records_dropped()),
        status.ok ? "writer ok" : ("writer FAILED: " + status.error).c_str());
    std::cout << summary;
    record_json = {{"directory", o.record},
                   {"phases", phased->phases()},
                   {"phase_seconds", o.phase_seconds},
                   {"p99_without_us", off_p99},
                   {"p99_with_us", on_p99},
                   {"p99_median_without_us", off_median},
                   {"p99_median_with_us", on_median},
                   {"ratio_with_without", ratio},
                   {"telemetry_records", recorder->records_written(recording::Stream::kTelemetry)},
                   {"scene_records", recorder->records_written(recording::Stream::kScene)},
                   {"records_dropped", recorder->records_dropped()},
                   {"writer_ok", status.ok},
                   {"writer_error", status.error}};
  }
  if (!valid) {
    const std::string line =
        "rt-bench: INVALID RUN: " + invalid_reason +
        " -- the loop figures above are not a measurement (only runs without faults count)";
    std::cout << line << "\n";
    std::cerr << "rhp." << line << "\n";
  }

  if (!o.json.empty()) {
    nlohmann::json j;
    j["rate_hz"] = o.rate_hz;
    j["seconds"] = o.seconds;
    j["cycles"] = s.cycles;
    j["loop_p50_us"] = loop_p50;
    j["loop_p99_us"] = loop_p99;
    j["loop_max_us"] = loop_max;
    j["loop_mean_us"] = s.wake_latency.mean_ns() / 1000.0;
    j["cyclictest_p50_us"] = ct.p50_us;
    j["cyclictest_p99_us"] = ct.p99_us;
    j["cyclictest_max_us"] = ct.max_us;
    j["cyclictest_samples"] = ct.samples + ct.overflows;
    j["ratio_p50"] = ratio_p50;
    j["ratio_p99"] = ratio_p99;
    j["ratio_max"] = ratio_max;
    j["overruns"] = s.overruns;
    j["periods_skipped"] = s.periods_skipped;
    j["max_skip_burst"] = s.max_skip_burst;
    j["compute_p50_us"] = us(s.compute.quantile_ns(0.5));
    j["compute_p99_us"] = us(s.compute.quantile_ns(0.99));
    j["compute_max_us"] = us(s.compute.max_ns());
    j["cpu_us_per_cycle"] = s.cpu_ns_per_cycle() / 1000.0;
    j["bus"] = session.loopback() ? "loopback" : "socketcan";
    j["bus_load_share"] = session.bus_load().share;
    j["bus_load_ok"] = session.bus_load().ok;
    j["bus_load_message"] = session.bus_load().message;
    j["stress"] = o.stress;
    j["planner"] = o.planner;
    j["planner_decisions"] = planner_decisions;
    j["cyclictest_cpu"] = ct_cpu;
    j["rt_setup_ok"] = s.rt_report.all_ok();
    j["rt_setup"] = s.rt_report.summary();
    j["kernel_preemption"] = rhp::rt::to_string(preemption.model);
    j["kernel_preemption_source"] = preemption.source;
    j["master_state"] = hal::canopen::to_string(last.master);
    j["master_fault"] = hal::canopen::to_string(last.fault.cause);
    j["moves_completed"] = motions_done;
    j["moves_rejected"] = motions_rejected;
    j["setpoint_failures"] = setpoint_failures;
    j["valid"] = valid;
    j["master_faulted"] = faulted;
    j["invalid_reason"] = invalid_reason;
    j["virtual_arm_sched"] = arm_sched;
    j["virtual_arm_fifo"] = arm_fifo;
    if (!record_json.is_null()) j["recording"] = record_json;
    std::ofstream out(o.json);
    out << j.dump(2) << "\n";
    if (!out) {
      throw std::runtime_error("cannot write " + o.json);
    }
  }
  if (!valid) return 3;
  return ct.ok ? 0 : 1;
}

void setup_rt_bench(CLI::App& sub) {
  auto o = std::make_shared<BenchOptions>();
  o->config = rhp::config::default_config_dir() + "/cell.yaml";
  sub.add_option("--rate", o->rate_hz, "control rate, Hz")->check(CLI::Range(10.0, 1000.0));
  sub.add_option("--seconds", o->seconds, "length of the loaded measurement window")
      ->check(CLI::Range(1.0, 3600.0));
  sub.add_option("--json", o->json, "write the figures to this JSON file");
  sub.add_option("--config", o->config, "cell description")->check(CLI::ExistingFile);
  sub.add_option("--iface", o->iface, "CAN interface; default: a private loopback bus");
  sub.add_flag("!--no-stress", o->stress, "do not load the cores with stress-ng");
  sub.add_flag("--planner", o->planner,
               "run the cell's RHP planner beside the loop, searching back to back on "
               "planner.cpus (default: the other core), as rhpd does");
  sub.add_option("--inject", o->inject,
                 "fault injection into the virtual arm, '<ms after its start>:<command>' "
                 "(repeatable; a faulted run is reported invalid, exit code 3)");
  sub.add_option("--record", o->record,
                 "also measure session recording: alternate phases without/with recording into "
                 "this new session directory and compare the loop's wake-up p99");
  sub.add_option("--phase-seconds", o->phase_seconds,
                 "length of each phase with --record (at least two phases run)")
      ->check(CLI::Range(0.5, 600.0));
  sub.add_option("--cyclictest-cpu", o->cyclictest_cpu,
                 "CPU for cyclictest (-1: none; default: the core next to the loop's)");
  sub.callback([o] {
    try {
      rhp::app::set_exit_code(run_bench(*o));
    } catch (const std::exception& e) {
      std::cerr << "rhp.rt-bench: error: " << e.what() << "\n";
      rhp::app::set_exit_code(1);
    }
  });
}

const bool kRegistered = rhp::app::register_command(
    {"rt-bench", "Control loop vs cyclictest under load, against the virtual arm",
     &setup_rt_bench});

}  // namespace
