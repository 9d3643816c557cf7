#include "rhp/app/arm_session.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <thread>

namespace rhp::app {

using hal::arm::Joint;
using hal::arm::JointVector;
using hal::arm::kJointCount;
using hal::arm::kJointNames;
using hal::canopen::Cia402State;
using hal::canopen::MasterState;
using rt::ArmController;
using rt::ArmMotion;
using rt::ArmRequest;
using rt::ArmSnapshot;
using rt::ControlLoop;
using rt::LogLevel;
using rt::LoopConfig;
using rt::LoopStats;
using rt::RtLog;

namespace {

bool all_in(const ArmSnapshot& s, Cia402State state) {
  for (auto st : s.states) {
    if (st != state) {
      return false;
    }
  }
  return true;
}

}  // namespace

ArmSession::ArmSession(const ArmSessionOptions& options)
    : options_(options),
      clock_(options.clock != nullptr ? *options.clock : lockfree::monotonic_clock()),
      arm_(hal::arm::load_arm_config(options.config_path)),
      can_(hal::canopen::load_can_config(options.config_path)) {
  const config::Reader arm_section = config::Reader::load_file(options.config_path).section("arm");
  LoopConfig loop_cfg;
  loop_cfg.rt = options.rt ? *options.rt : rt::read_rt_settings(arm_section.optional_section("rt"));
  rate_hz_ = options.rate_hz ? *options.rate_hz : arm_.control.rate_hz;
  loop_cfg.rate_hz = rate_hz_;
  if (!options.iface.empty()) {
    can_.interface = options.iface;
  }
  // The master's SYNC period is the control period: one SYNC per cycle. The configured TPDO
  // timeout is a cycle count meant for the configured SYNC period: keep its duration when the
  // rate is changed (e.g. 3 cycles at 4 ms stay 12 ms = 12 cycles at 1 kHz).
  const std::int64_t period_ns = rt::period_ns_of(rate_hz_);
  const int configured_period_us = can_.sync_period_us;
  can_.sync_period_us = static_cast<int>(period_ns / 1000);
  if (can_.sync_period_us < configured_period_us) {
    can_.pdo_timeout_cycles = static_cast<int>(std::ceil(
        static_cast<double>(can_.pdo_timeout_cycles) * configured_period_us / can_.sync_period_us));
  }
  if (can_.sync_period_us < 1000) {
    throw ArmSessionError("control rate " + std::to_string(rate_hz_) +
                          " Hz: the CANopen master supports SYNC periods >= 1000 us (<= 1 kHz)");
  }

  const bool loopback_requested =
      can_.interface.rfind("loop:", 0) == 0 || !hal::can::interface_exists(can_.interface);
  bus_load_ = hal::canopen::compute_bus_load(hal::canopen::master_bus_load_input(
      can_.bitrate, rate_hz_, static_cast<int>(can_.drives.size()), can_.heartbeat_producer_ms,
      arm_.control.bus_load_limit));
  if (!bus_load_.ok) {
    if (!(loopback_requested && options.allow_overload_on_loopback)) {
      throw hal::canopen::BusLoadError("refused: " + bus_load_.message);
    }
    say("warning: " + bus_load_.message +
        " -- over the limit for a real bus; running on the loopback bus, which has no bitrate");
  }

  if (!options.can_log_path.empty()) {
    can_logger_ = std::make_unique<hal::can::CanLogger>(options.can_log_path, 20, clock_);
  }
  rt_log_ = std::make_unique<RtLog>(RtLog::Sinks{stderr, LogLevel::kInfo}, clock_);
  auto sink = [this](const std::string& line) { say(line); };
  master_ = hal::canopen::CanopenMaster::open(can_, hal::can::BusSelection::kAuto,
                                              can_logger_.get(), sink, clock_);
  loopback_ = loopback_requested;
  controller_ = std::make_unique<ArmController>(arm_, *master_, rt_log_.get());
  loop_ = std::make_unique<ControlLoop>(loop_cfg, *controller_, clock_);
}

ArmSession::~ArmSession() {
  if (running_) {
    try {
      (void)stop();
    } catch (...) {
      // Destructor: the loop's own on_stop already commanded the safe state.
    }
  }
}

void ArmSession::say(const std::string& line) const {
  if (options_.log) {
    options_.log(line);
  } else {
    std::cerr << line << "\n";
  }
}

void ArmSession::start() {
  rt_log_->start();
  loop_->start();
  running_ = true;
  try {
    // The loop must be cycling (draining the RT bus, producing SYNC) before the drives boot:
    // RT setup (mlockall of a large process) can take tens of milliseconds.
    (void)snapshot(5.0);
    master_->configure();
    // Configured is not yet reported: wait for every drive's first TPDO (a known 402 state and
    // its real position) so that nothing reads the zeros of "nothing received yet".
    wait_for(
        [](const ArmSnapshot& s) {
          for (const Cia402State state : s.states)
            if (state == Cia402State::kUnknown) return false;
          return true;
        },
        2.0, "first drive status");
  } catch (...) {
    (void)stop();
    throw;
  }
  last_ = snapshot(1.0);
  const std::string rt_summary = loop_->stats().rt_report.summary();
  if (!rt_summary.empty()) {
    say("rt setup:\n" + rt_summary.substr(0, rt_summary.size() - 1));
  }
  // What bounds the control thread's wake-up beyond its own settings.
  say(rt::kernel_preemption().message());
}

ArmSnapshot ArmSession::snapshot(double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  ArmSnapshot s;
  while (!controller_->latest(s)) {
    if (std::chrono::steady_clock::now() > end) {
      throw ArmSessionError("no snapshot from the control loop within " +
                            std::to_string(timeout_s) + " s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  last_ = s;
  if (options_.on_snapshot) options_.on_snapshot(s);
  return s;
}

void ArmSession::wait_for(const std::function<bool(const ArmSnapshot&)>& done, double timeout_s,
                          const char* what, bool fail_on_fault) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    ArmSnapshot s;
    if (controller_->latest(s)) {
      last_ = s;
      if (options_.on_snapshot) options_.on_snapshot(s);
      // A fault first: it also ends a motion (the drives stop), which must not read as done.
      if (fail_on_fault && s.master == MasterState::kFaulted) {
        throw ArmSessionError(std::string(what) + ": master faulted\n" + describe(s));
      }
      if (done(s)) {
        return;
      }
    }
    if (options_.cancel != nullptr && options_.cancel->load()) {
      throw ArmSessionError(std::string(what) + ": cancelled");
    }
    if (std::chrono::steady_clock::now() > end) {
      throw ArmSessionError(std::string(what) + ": timed out after " + std::to_string(timeout_s) +
                            " s\n" + describe(last_));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

void ArmSession::enable(double timeout_s) {
  if (!controller_->request(ArmRequest::kEnable)) {
    throw ArmSessionError("enable: request queue full");
  }
  wait_for([](const ArmSnapshot& s) { return s.all_enabled; }, timeout_s, "enable");
}

void ArmSession::disable(double timeout_s) {
  if (snapshot().master == MasterState::kFaulted) {
    throw ArmSessionError(
        "disable: the master is faulted and holds the drives in quick stop; "
        "run fault-reset first\n" +
        describe(last_));
  }
  if (!controller_->request(ArmRequest::kDisable)) {
    throw ArmSessionError("disable: request queue full");
  }
  wait_for([](const ArmSnapshot& s) { return all_in(s, Cia402State::kSwitchOnDisabled); },
           timeout_s, "disable", false);
}

void ArmSession::fault_reset(double timeout_s) {
  if (!controller_->request(ArmRequest::kFaultReset)) {
    throw ArmSessionError("fault-reset: request queue full");
  }
  wait_for([](const ArmSnapshot& s) { return s.master != MasterState::kFaulted; }, timeout_s,
           "fault-reset", false);
}

hal::arm::Trajectory ArmSession::submit(const scene::CellAction& action) {
  // A new plan starts where the last queued one ends; with nothing pending, at the held setpoint.
  const ArmMotion& m = controller_->motion();
  if (m.completed() + m.rejected() >= m.submitted()) {
    plan_from_ = snapshot().setpoint;
  }
  // A Cartesian move starts from a Cartesian pose: from a joint configuration outside the
  // reachable workspace (e.g. the power-on pose at full extension) only a joint move can help.
  const hal::arm::PlanarPose start = arm_.model.forward(plan_from_);
  const hal::arm::IkStatus start_status = arm_.model.check_workspace(start);
  if (start_status != hal::arm::IkStatus::kOk) {
    throw ArmSessionError("move: the arm starts outside its Cartesian workspace (" +
                          std::string(hal::arm::to_string(start_status)) + " at x " +
                          std::to_string(start.x) + " m, y " + std::to_string(start.y) +
                          " m); run `rhp arm home` first");
  }
  const hal::arm::Trajectory t =
      hal::arm::plan_action(arm_.model, arm_.motion, plan_from_, action, 1.0 / rate_hz_);
  if (!controller_->submit(t)) {
    throw ArmSessionError("move: trajectory queue full");
  }
  plan_from_ = t.goal();
  return t;
}

void ArmSession::wait_motion(double timeout_s) {
  const ArmMotion& m = controller_->motion();
  // Every trajectory anyone submitted (the executive's during a task too) has ended.
  wait_for([&](const ArmSnapshot&) { return m.completed() + m.rejected() >= m.submitted(); },
           timeout_s, "motion");
  if (m.rejected() > 0) {
    throw ArmSessionError("motion: " + std::to_string(m.rejected()) +
                          " trajectories rejected (start away from the held setpoint)");
  }
}

void ArmSession::move(const scene::CellAction& action, double timeout_s) {
  if (!last_.all_enabled) {
    throw ArmSessionError("move: drives are not enabled (run enable first)");
  }
  (void)submit(action);
  wait_motion(timeout_s);
  settle();
}

void ArmSession::settle(double tolerance, double timeout_s) {
  wait_for(
      [&](const ArmSnapshot& s) {
        for (std::size_t j = 0; j < kJointCount; ++j) {
          if (std::fabs(s.measured[j] - s.setpoint[j]) > tolerance) {
            return false;
          }
        }
        return true;
      },
      timeout_s, "settle");
}

void ArmSession::home(double speed_fraction, double timeout_s) {
  if (!last_.all_enabled) {
    throw ArmSessionError("home: drives are not enabled");
  }
  const ArmMotion& m = controller_->motion();
  if (m.completed() + m.rejected() < m.submitted()) {
    throw ArmSessionError("home: a motion is still running");
  }
  (void)snapshot();
  JointVector goal = arm_.motion.home;
  goal[hal::arm::index(Joint::kLift)] = arm_.motion.work_height;
  const hal::arm::Trajectory t =
      hal::arm::plan_joint_move(arm_.model, last_.setpoint, goal, 1.0 / rate_hz_, speed_fraction);
  if (!controller_->submit(t)) {
    throw ArmSessionError("home: trajectory queue full");
  }
  wait_motion(timeout_s);
  settle();
}

const LoopStats& ArmSession::stop() {
  if (running_) {
    loop_->request_stop();
    running_ = false;
    loop_->join();
    rt_log_->stop();
    if (can_logger_) {
      can_logger_->flush();
    }
  }
  return loop_->stats();
}

std::string ArmSession::describe(const ArmSnapshot& s) const {
  std::string out;
  char line[200];
  std::snprintf(
      line, sizeof line, "master: %s  cycle %llu  fault: %s", to_string(s.master),
      static_cast<unsigned long long>(s.cycle),
      s.fault.cause == hal::canopen::FaultCause::kNone ? "none" : to_string(s.fault.cause));
  out += line;
  if (s.fault.cause != hal::canopen::FaultCause::kNone) {
    std::snprintf(line, sizeof line, " (drive %d, code 0x%X, cycle %llu)", s.fault.drive,
                  s.fault.code, static_cast<unsigned long long>(s.fault.cycle));
    out += line;
  }
  out += "\n";
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const bool rotary = j <= hal::arm::index(Joint::kWrist);
    unsigned node = 0;
    for (const auto& d : can_.drives) {
      if (d.name == kJointNames[j]) {
        node = d.node_id;
      }
    }
    std::snprintf(line, sizeof line,
                  "  %-8s node %3u  %-22s %10d counts  %9.4f %s  setpoint %9.4f\n", kJointNames[j],
                  node, to_string(s.states[j]), s.position_counts[j], s.measured[j],
                  rotary ? "rad" : "m  ", s.setpoint[j]);
    out += line;
  }
  const hal::arm::PlanarPose p = arm_.model.forward(s.measured);
  const hal::arm::IkStatus where = arm_.model.check_workspace(p);
  std::snprintf(line, sizeof line, "  tool: x %.4f m  y %.4f m  yaw %.4f rad  (%s)", p.x, p.y,
                p.yaw, where == hal::arm::IkStatus::kOk ? "in workspace" : to_string(where));
  out += line;
  return out;
}

}  // namespace rhp::app
