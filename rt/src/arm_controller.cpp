#include "rhp/rt/arm_controller.h"

#include <stdexcept>
#include <string>

#include "rhp/hal/arm/joint_drives.h"

namespace rhp::rt {

using hal::arm::Joint;
using hal::arm::JointVector;
using hal::arm::kJointCount;
using hal::arm::kJointNames;
using hal::canopen::Cia402State;
using hal::canopen::DriveGoal;
using hal::canopen::MasterState;

ArmController::ArmController(const hal::arm::ArmConfig& arm, hal::canopen::CanopenMaster& master,
                             RtLog* log)
    : model_(arm.model),
      master_(master),
      log_(log),
      drive_of_joint_(hal::arm::drive_of_each_joint(master.config().drives)),
      motion_(arm.model, arm.motion.home) {}

JointVector ArmController::measured() const noexcept {
  JointVector q{};
  for (std::size_t j = 0; j < kJointCount; ++j) {
    q[j] = model_.from_counts(static_cast<Joint>(j),
                              master_.drive(drive_of_joint_[j]).position_counts);
  }
  return q;
}

CycleStatus ArmController::on_cycle(const CycleContext& context) noexcept {
  ArmRequest r{};
  while (requests_.try_pop(r)) {
    switch (r) {
      case ArmRequest::kEnable:
        master_.command(DriveGoal::kEnabled);
        break;
      case ArmRequest::kDisable:
        master_.command(DriveGoal::kDisabled);
        break;
      case ArmRequest::kQuickStop:
        master_.command(DriveGoal::kQuickStop);
        break;
      case ArmRequest::kFaultReset:
        master_.request_fault_reset();
        break;
    }
  }

  const bool enabled = master_.all_in(Cia402State::kOperationEnabled) && !master_.faulted();
  const JointVector now_measured = measured();
  if (enabled) {
    if (!was_enabled_) {
      motion_.reset_hold(now_measured);
    }
    bool ok = true;
    const JointVector& q = motion_.step(context, ok);
    for (std::size_t j = 0; j < kJointCount && ok; ++j) {
      std::int32_t counts = 0;
      if (model_.to_counts(static_cast<Joint>(j), q[j], counts)) {
        master_.set_target(drive_of_joint_[j], counts);
      } else {
        ok = false;
      }
    }
    if (!ok) {
      setpoint_failures_.fetch_add(1, std::memory_order_relaxed);
      master_.command(DriveGoal::kQuickStop);
      motion_.reset_hold(now_measured);
      if (log_ != nullptr) {
        (void)log_->log(LogLevel::kError, "setpoint failure in cycle {}: quick stop",
                        {static_cast<double>(context.cycle)});
      }
    }
  } else {
    motion_.reset_hold(now_measured);
  }
  was_enabled_ = enabled;

  (void)master_.cycle();

  const MasterState state = master_.state();
  if (state != last_master_state_ && log_ != nullptr) {
    if (state == MasterState::kFaulted) {
      (void)log_->log(
          LogLevel::kError, "master faulted in cycle {}: cause {} drive {} code {}",
          {static_cast<double>(context.cycle), static_cast<double>(master_.fault().cause),
           static_cast<double>(master_.fault().drive), static_cast<double>(master_.fault().code)});
    } else {
      (void)log_->log(LogLevel::kInfo, "master state {} in cycle {}",
                      {static_cast<double>(state), static_cast<double>(context.cycle)});
    }
  }
  last_master_state_ = state;

  ArmSnapshot snap;
  snap.cycle = context.cycle;
  snap.master = state;
  snap.fault = master_.fault();
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const auto& d = master_.drive(drive_of_joint_[j]);
    snap.states[j] = d.state;
    snap.position_counts[j] = d.position_counts;
  }
  snap.measured = measured();  // after cycle(): includes this cycle's TPDOs
  snap.setpoint = motion_.setpoint();
  snap.all_enabled = enabled;
  snap.motion_active = motion_.active();
  snapshots_.write(snap);
  if (observer_ != nullptr) observer_->on_cycle_end(context, snap);
  cycles_completed_.fetch_add(1, std::memory_order_relaxed);
  return CycleStatus::kContinue;
}

void ArmController::on_stop(StopReason /*reason*/) noexcept {
  bool any_enabled = false;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    any_enabled =
        any_enabled || master_.drive(drive_of_joint_[j]).state == Cia402State::kOperationEnabled;
  }
  if (any_enabled) {
    master_.command(DriveGoal::kQuickStop);
    (void)master_.cycle();
  }
}

}  // namespace rhp::rt
