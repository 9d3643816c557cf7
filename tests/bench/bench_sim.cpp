// Simulator benchmarks: simulated actions per second per core, ODE steps per second, cost against
// the number of objects (1..5), and the overhead of the World/task layer over a raw ODE loop that
// steps the same scene the same way (the dynamic tool: palm on an LMotor and an AMotor, fingers on
// slider motors, the World's servo commands each step; see RawOdeScene) — printed as a ratio of
// medians measured side by side, with a check that the raw loop reproduces the World's trajectory.
//
// An action (BM_WorldAction, the table) is one 15 cm push: its motion, dx / max_linear_speed /
// step_s steps, then settling for settle_min_s up to settle_max_s; "settled" is the share of
// actions that came to rest before settle_max_s (steps/action at its maximum means they never do).
//
//   build/bin/bench_sim                      # all benchmarks, then the overhead table
//   build/bin/bench_sim --benchmark_filter=Action --benchmark_repetitions=5
#include <benchmark/benchmark.h>
#include <ode/ode.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "rhp/app/evaluation.h"
#include "rhp/sim/config.h"
#include "rhp/sim/world.h"

namespace {

using rhp::sim::Action;
using rhp::sim::JawCommand;
using rhp::sim::ObjectSpec;
using rhp::sim::ShapeKind;
using rhp::sim::Task;
using rhp::sim::World;
using rhp::sim::WorldConfig;

/// `objects` alternating boxes and cylinders in a row along +x, the gripper behind the first with
/// its jaw open and its right finger on the row's line: a push of 15 cm drives the finger into the
/// row, which it shoves along (the open jaw centred on the row would straddle it and touch
/// nothing).
Task row_task(int objects) {
  Task t;
  for (int i = 0; i < objects; ++i) {
    ObjectSpec o;
    o.shape = i % 2 == 0 ? ShapeKind::kBox : ShapeKind::kCylinder;
    o.size_x = o.size_y = 0.04;
    o.height = 0.05;
    o.mass_kg = 0.1;
    o.friction = 0.5;
    o.x = -0.15 + 0.06 * i;
    o.y = 0.0;
    t.objects.push_back(o);
  }
  t.region_x = 0.2;
  t.region_y = 0.2;
  t.gripper_x = -0.22;
  const rhp::sim::GripperConfig gripper;
  t.gripper_y = (gripper.jaw_open_gap + gripper.finger_width) / 2;
  return t;
}

const Action kPush{0.15, 0.0, 0.0, JawCommand::kKeep};

void BM_WorldAction(benchmark::State& state) {
  const WorldConfig config;
  World world(row_task(static_cast<int>(state.range(0))), config);
  const rhp::sim::WorldSnapshot start = world.snapshot();
  std::int64_t steps = 0;
  std::int64_t settled = 0;
  for (auto _ : state) {
    world.restore(start);
    const rhp::sim::ActionResult result = world.execute(kPush);
    steps += result.steps;
    settled += result.settled ? 1 : 0;
  }
  state.counters["actions/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
  state.counters["steps/action"] =
      static_cast<double>(steps) / static_cast<double>(state.iterations());
  state.counters["settled"] =
      static_cast<double>(settled) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_WorldAction)->DenseRange(1, 5)->Unit(benchmark::kMillisecond);

void BM_WorldStep(benchmark::State& state) {
  const WorldConfig config;
  World world(row_task(static_cast<int>(state.range(0))), config);
  for (auto _ : state) world.step(1);
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_WorldStep)->DenseRange(1, 5)->Unit(benchmark::kMicrosecond);

/// The baseline: the World's scene built and stepped with raw ODE calls only (no World layer).
///
/// Same world parameters (gravity, ERP, CFM, contact max correcting velocity, no auto-disable,
/// self-threaded dWorldStep), same bodies created in the same order (objects, then the palm with
/// gravity off and the two fingers on slider joints without stops, then the LMotor with 3 world
/// axes and the AMotor in user mode with 3 world axes), same contacts (Approx1, soft ERP/CFM,
/// friction sqrt(mu_a * mu_b), fingers 0.6; max_contacts points per pair, 8 for a cylinder on
/// the table; no finger-finger and no finger-table pairs). Each step sets the motors as the World
/// does during a straight push and the hold after it: velocity servos on the palm pose
/// (feedforward plus 0.5 of the error per step, LMotor axis 0 along the commanded planar
/// velocity, roll and pitch held upright) and the open jaw's finger servos. The force limits do
/// not change during a push, so they are set once. Resetting puts every body back and the space's
/// geoms in their canonical order, as World::restore does, so a push reproduces the World's
/// trajectory bit for bit (checked under the overhead table).
class RawOdeScene {
 public:
  RawOdeScene(const Task& task, const WorldConfig& c) : config_(c) {
    rhp::sim::ensure_ode_ready_for_this_thread();
    const auto& g = c.gripper;
    world_ = dWorldCreate();
    threading_ = dThreadingAllocateSelfThreadedImplementation();
    dWorldSetStepThreadingImplementation(world_, dThreadingImplementationGetFunctions(threading_),
                                         threading_);
    dWorldSetGravity(world_, 0, 0, -c.gravity);
    dWorldSetAutoDisableFlag(world_, 0);
    dWorldSetERP(world_, 0.2);
    dWorldSetCFM(world_, 1e-6);
    dWorldSetContactMaxCorrectingVel(world_, kMaxCorrectingVel);
    space_ = dSimpleSpaceCreate(nullptr);
    contacts_ = dJointGroupCreate(0);
    // Each geom's data points at its friction coefficient (stable storage: reserved up front).
    friction_.reserve(task.objects.size() + 2);
    friction_.push_back(c.table_friction);
    friction_.push_back(kFingerFriction);
    table_ = dCreateBox(space_, c.table_size_x, c.table_size_y, c.table_thickness);
    dGeomSetPosition(table_, 0, 0, -c.table_thickness / 2);
    dGeomSetData(table_, &friction_[0]);
    geoms_.push_back(table_);
    for (const ObjectSpec& o : task.objects) {
      dBodyID body = dBodyCreate(world_);
      dMass mass;
      dGeomID geom = nullptr;
      if (o.shape == ShapeKind::kBox) {
        dMassSetBoxTotal(&mass, o.mass_kg, o.size_x, o.size_y, o.height);
        geom = dCreateBox(space_, o.size_x, o.size_y, o.height);
      } else {
        dMassSetCylinderTotal(&mass, o.mass_kg, 3, o.size_x / 2, o.height);
        geom = dCreateCylinder(space_, o.size_x / 2, o.height);
      }
      dBodySetMass(body, &mass);
      dGeomSetBody(geom, body);
      friction_.push_back(o.friction);
      dGeomSetData(geom, &friction_.back());
      dBodySetPosition(body, o.x, o.y, o.height / 2);
      dQuaternion q = {std::cos(o.yaw / 2), 0, 0, std::sin(o.yaw / 2)};
      dBodySetQuaternion(body, q);
      bodies_.push_back(body);
      geoms_.push_back(geom);
    }
    // The tool: palm at the task's pose, fingers beside it with the jaw open, all at tool_z.
    tool_z_ = g.finger_clearance + g.finger_height / 2;
    const double c0 = std::cos(task.gripper_yaw);
    const double s0 = std::sin(task.gripper_yaw);
    const dQuaternion q0 = {std::cos(task.gripper_yaw / 2), 0, 0, std::sin(task.gripper_yaw / 2)};
    const double offset = g.jaw_open_gap / 2 + g.finger_width / 2;
    auto place = [&](dBodyID body, double lateral) {
      dBodySetPosition(body, task.gripper_x - s0 * lateral, task.gripper_y + c0 * lateral, tool_z_);
      dBodySetQuaternion(body, q0);
    };
    palm_ = dBodyCreate(world_);
    dMass mass;
    dMassSetBoxTotal(&mass, g.palm_mass_kg, 0.04, g.jaw_open_gap + 2 * g.finger_width, 0.02);
    dBodySetMass(palm_, &mass);
    dBodySetGravityMode(palm_, 0);
    place(palm_, 0.0);
    const dReal* rot = dBodyGetRotation(palm_);
    const double axis_y[3] = {rot[1], rot[5], rot[9]};
    for (int f = 0; f < 2; ++f) {
      finger_body_[f] = dBodyCreate(world_);
      dMassSetBoxTotal(&mass, g.finger_mass_kg, g.finger_length, g.finger_width, g.finger_height);
      dBodySetMass(finger_body_[f], &mass);
      dBodySetGravityMode(finger_body_[f], 0);
      place(finger_body_[f], f == 0 ? offset : -offset);
      finger_geom_[f] = dCreateBox(space_, g.finger_length, g.finger_width, g.finger_height);
      dGeomSetBody(finger_geom_[f], finger_body_[f]);
      dGeomSetData(finger_geom_[f], &friction_[1]);
      geoms_.push_back(finger_geom_[f]);
      slider_[f] = dJointCreateSlider(world_, nullptr);
      dJointAttach(slider_[f], palm_, finger_body_[f]);
      dJointSetSliderAxis(slider_[f], axis_y[0], axis_y[1], axis_y[2]);
      dJointSetSliderParam(slider_[f], dParamFMax, g.grip_force);
    }
    lmotor_ = dJointCreateLMotor(world_, nullptr);
    dJointAttach(lmotor_, palm_, nullptr);
    dJointSetLMotorNumAxes(lmotor_, 3);
    dJointSetLMotorAxis(lmotor_, 0, 0, 1, 0, 0);
    dJointSetLMotorAxis(lmotor_, 1, 0, 0, 1, 0);
    dJointSetLMotorAxis(lmotor_, 2, 0, 0, 0, 1);
    dJointSetLMotorParam(lmotor_, dParamFMax, g.push_force);
    dJointSetLMotorParam(lmotor_, dParamFMax2, g.push_force);
    dJointSetLMotorParam(lmotor_, dParamFMax3, kHoldForceN);
    amotor_ = dJointCreateAMotor(world_, nullptr);
    dJointAttach(amotor_, palm_, nullptr);
    dJointSetAMotorMode(amotor_, dAMotorUser);
    dJointSetAMotorNumAxes(amotor_, 3);
    dJointSetAMotorAxis(amotor_, 0, 0, 1, 0, 0);
    dJointSetAMotorAxis(amotor_, 1, 0, 0, 1, 0);
    dJointSetAMotorAxis(amotor_, 2, 0, 0, 0, 1);
    dJointSetAMotorParam(amotor_, dParamFMax, kHoldTorqueNm);
    dJointSetAMotorParam(amotor_, dParamFMax2, kHoldTorqueNm);
    dJointSetAMotorParam(amotor_, dParamFMax3, g.push_torque);
    ref_x_ = task.gripper_x;
    ref_y_ = task.gripper_y;
    ref_yaw_ = task.gripper_yaw;
    all_bodies_ = bodies_;
    all_bodies_.push_back(palm_);
    all_bodies_.push_back(finger_body_[0]);
    all_bodies_.push_back(finger_body_[1]);
    for (dBodyID b : all_bodies_) {
      const dReal* p = dBodyGetPosition(b);
      const dReal* q = dBodyGetQuaternion(b);
      start_.push_back({p[0], p[1], p[2], q[0], q[1], q[2], q[3]});
    }
  }
  RawOdeScene(const RawOdeScene&) = delete;
  RawOdeScene& operator=(const RawOdeScene&) = delete;
  ~RawOdeScene() {
    dJointGroupDestroy(contacts_);
    dSpaceDestroy(space_);
    dWorldSetStepThreadingImplementation(world_, nullptr, nullptr);
    dWorldDestroy(world_);
    dThreadingFreeImplementation(threading_);
  }

  /// Back to the start state: every body at its start pose at rest, the geoms in creation order.
  void reset() {
    for (dGeomID geom : geoms_) {
      dSpaceRemove(space_, geom);
      dSpaceAdd(space_, geom);
    }
    for (std::size_t i = 0; i < all_bodies_.size(); ++i) {
      const auto& s = start_[i];
      dBodyID b = all_bodies_[i];
      dBodySetPosition(b, s[0], s[1], s[2]);
      const dQuaternion q = {s[3], s[4], s[5], s[6]};
      dBodySetQuaternion(b, q);
      dBodySetLinearVel(b, 0, 0, 0);
      dBodySetAngularVel(b, 0, 0, 0);
      dBodySetForce(b, 0, 0, 0);
      dBodySetTorque(b, 0, 0, 0);
    }
    ref_x_ = start_[bodies_.size()][0];
    ref_y_ = start_[bodies_.size()][1];
    ref_yaw_ = yaw_of(dBodyGetQuaternion(palm_));
  }

  /// `steps` steps: the tool pushed `dx` along +x at constant speed over the first
  /// `moving_steps` (its reference moving in a straight line from where the palm is), then held at
  /// the end of the push. With `moving_steps` 0 it holds where its reference is.
  void run(int steps, int moving_steps, double dx) {
    double vx_ff = 0.0;
    double x0 = ref_x_;
    double x1 = ref_x_;
    if (moving_steps > 0) {
      const dReal* p = dBodyGetPosition(palm_);
      x0 = p[0];
      x1 = x0 + dx;
      ref_y_ = p[1];
      ref_yaw_ = yaw_of(dBodyGetQuaternion(palm_));
      vx_ff = (x1 - x0) / (moving_steps * config_.step_s);
    }
    for (int k = 1; k <= steps; ++k) {
      if (k <= moving_steps) {
        ref_x_ = x0 + static_cast<double>(k) / moving_steps * (x1 - x0);
      } else {
        vx_ff = 0.0;
        ref_x_ = x1;
      }
      set_motors(vx_ff);
      dSpaceCollide(space_, this, &RawOdeScene::near_callback);
      dWorldStep(world_, config_.step_s);
      dJointGroupEmpty(contacts_);
    }
  }

  /// Largest difference of any object's position from the World's snapshot (m).
  double max_object_difference(const rhp::sim::WorldSnapshot& snap) const {
    double d = 0.0;
    for (std::size_t i = 0; i < bodies_.size(); ++i) {
      const dReal* p = dBodyGetPosition(bodies_[i]);
      for (int j = 0; j < 3; ++j) d = std::max(d, std::abs(p[j] - snap.objects[i].position[j]));
    }
    return d;
  }

 private:
  // The World's control constants (sim/src/world.cpp).
  static constexpr double kTrackingGainPerStep = 0.5;
  static constexpr double kHoldForceN = 500.0;
  static constexpr double kHoldTorqueNm = 50.0;
  static constexpr double kMaxCorrectingVel = 0.05;
  static constexpr double kFingerFriction = 0.6;

  static double yaw_of(const dReal* q) {
    return std::atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]));
  }

  /// The motor velocities of one step: the palm servoed onto its reference (moving at `vx_ff`
  /// along +x) within the speed limits, kept upright at tool_z, the fingers servoed open.
  void set_motors(double vx_ff) {
    const auto& g = config_.gripper;
    const double k = kTrackingGainPerStep / config_.step_s;
    const dReal* p = dBodyGetPosition(palm_);
    const double yaw = yaw_of(dBodyGetQuaternion(palm_));
    double vx = vx_ff + k * (ref_x_ - p[0]);
    double vy = k * (ref_y_ - p[1]);
    const double v_limit = 2 * config_.max_linear_speed;
    const double v = std::hypot(vx, vy);
    if (v > v_limit) {
      vx *= v_limit / v;
      vy *= v_limit / v;
    }
    const double w_limit = 2 * config_.max_angular_speed;
    const double wz = std::clamp(k * (ref_yaw_ - yaw), -w_limit, w_limit);
    const double vz = k * (tool_z_ - p[2]);
    const double heading = v > 1e-9 ? std::atan2(vy, vx) : yaw;
    const double ch = std::cos(heading);
    const double sh = std::sin(heading);
    dJointSetLMotorAxis(lmotor_, 0, 0, ch, sh, 0);
    dJointSetLMotorAxis(lmotor_, 1, 0, -sh, ch, 0);
    dJointSetLMotorParam(lmotor_, dParamVel, ch * vx + sh * vy);
    dJointSetLMotorParam(lmotor_, dParamVel2, -sh * vx + ch * vy);
    dJointSetLMotorParam(lmotor_, dParamVel3, vz);
    const dReal* r = dBodyGetRotation(palm_);
    dJointSetAMotorParam(amotor_, dParamVel, k * r[6]);
    dJointSetAMotorParam(amotor_, dParamVel2, -k * r[2]);
    dJointSetAMotorParam(amotor_, dParamVel3, wz);
    const double half_speed = g.jaw_speed / 2;
    for (dJointID s : slider_)
      dJointSetSliderParam(
          s, dParamVel,
          std::clamp(k * (0.0 - dJointGetSliderPosition(s)), -half_speed, half_speed));
  }

  static void near_callback(void* data, dGeomID a, dGeomID b) {
    auto* self = static_cast<RawOdeScene*>(data);
    const bool finger_a = a == self->finger_geom_[0] || a == self->finger_geom_[1];
    const bool finger_b = b == self->finger_geom_[0] || b == self->finger_geom_[1];
    if (finger_a && finger_b) return;
    if ((finger_a || finger_b) && (a == self->table_ || b == self->table_)) return;
    constexpr int kMaxContacts = 8;
    dContactGeom geoms[kMaxContacts];
    int max_contacts = std::clamp(self->config_.max_contacts, 1, kMaxContacts);
    // As the World does: a cylinder standing on the table gets its full rim support (8 points).
    const dGeomID other = a == self->table_ ? b : b == self->table_ ? a : nullptr;
    if (other != nullptr && dGeomGetClass(other) == dCylinderClass) max_contacts = kMaxContacts;
    const int n = dCollide(a, b, max_contacts, geoms, sizeof(dContactGeom));
    if (n == 0) return;
    const double mu = std::sqrt(*static_cast<const double*>(dGeomGetData(a)) *
                                *static_cast<const double*>(dGeomGetData(b)));
    dBodyID ba = dGeomGetBody(a);
    dBodyID bb = dGeomGetBody(b);
    for (int i = 0; i < n; ++i) {
      dContact contact{};
      contact.surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
      contact.surface.mu = mu;
      contact.surface.soft_erp = self->config_.contact_erp;
      contact.surface.soft_cfm = self->config_.contact_cfm;
      contact.geom = geoms[i];
      dJointAttach(dJointCreateContact(self->world_, self->contacts_, &contact), ba, bb);
    }
  }

  WorldConfig config_;
  dWorldID world_ = nullptr;
  dSpaceID space_ = nullptr;
  dJointGroupID contacts_ = nullptr;
  dThreadingImplementationID threading_ = nullptr;
  dGeomID table_ = nullptr;
  std::vector<dBodyID> bodies_;               ///< the objects
  std::vector<dBodyID> all_bodies_;           ///< objects, palm, left finger, right finger
  std::vector<dGeomID> geoms_;                ///< every geom, in creation order
  std::vector<double> friction_;              ///< table, fingers, then each object
  std::vector<std::array<double, 7>> start_;  ///< position and quaternion of all_bodies_
  dBodyID palm_ = nullptr;
  std::array<dBodyID, 2> finger_body_{};
  std::array<dGeomID, 2> finger_geom_{};
  std::array<dJointID, 2> slider_{};
  dJointID lmotor_ = nullptr;
  dJointID amotor_ = nullptr;
  double tool_z_ = 0.0;
  double ref_x_ = 0.0;  ///< the palm's reference pose
  double ref_y_ = 0.0;
  double ref_yaw_ = 0.0;
};

void BM_RawOdeStep(benchmark::State& state) {
  const WorldConfig config;
  RawOdeScene raw(row_task(static_cast<int>(state.range(0))), config);
  for (auto _ : state) raw.run(1, 0, 0.0);
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RawOdeStep)->DenseRange(1, 5)->Unit(benchmark::kMicrosecond);

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// World::execute of one push against the raw loop doing the same number of steps with the same
/// gripper motion, interleaved so that machine noise hits both alike; median of per-round ratios.
void print_overhead_table() {
  const WorldConfig config;
  constexpr int kRounds = 15;
  constexpr int kActionsPerRound = 20;
  std::printf("\nWorld layer overhead over raw ODE (same scene, same steps; median of %d rounds)\n",
              kRounds);
  std::printf("%8s %14s %14s %10s %12s\n", "objects", "world us/step", "raw us/step", "ratio",
              "steps/action");
  double max_difference = 0.0;  // raw against World object positions after one push
  for (int objects = 1; objects <= 5; ++objects) {
    const Task task = row_task(objects);
    World world(task, config);
    RawOdeScene raw(task, config);
    const rhp::sim::WorldSnapshot start = world.snapshot();
    world.restore(start);
    const int steps = world.execute(kPush).steps;
    const int moving =
        static_cast<int>(std::ceil(kPush.dx / config.max_linear_speed / config.step_s - 1e-9));
    raw.reset();
    raw.run(steps, moving, kPush.dx);
    max_difference = std::max(max_difference, raw.max_object_difference(world.snapshot()));
    std::vector<double> ratios;
    std::vector<double> world_us;
    std::vector<double> raw_us;
    for (int round = 0; round < kRounds; ++round) {
      auto t0 = std::chrono::steady_clock::now();
      int world_steps = 0;
      for (int a = 0; a < kActionsPerRound; ++a) {
        world.restore(start);
        world_steps += world.execute(kPush).steps;
      }
      const double world_s = seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      for (int a = 0; a < kActionsPerRound; ++a) {
        raw.reset();
        raw.run(steps, moving, kPush.dx);
      }
      const double raw_s = seconds_since(t0);
      const double w = world_s / world_steps * 1e6;
      const double r = raw_s / (steps * kActionsPerRound) * 1e6;
      world_us.push_back(w);
      raw_us.push_back(r);
      ratios.push_back(w / r);
    }
    std::printf("%8d %14.2f %14.2f %9.3fx %12d\n", objects, rhp::app::percentile(world_us, 50),
                rhp::app::percentile(raw_us, 50), rhp::app::percentile(ratios, 50), steps);
  }
  if (max_difference == 0.0)
    std::printf("baseline trajectory: bit-identical to the World's (object positions)\n");
  else
    std::printf("baseline trajectory: differs from the World's by up to %.3g m\n", max_difference);
  std::printf("goal: ratio <= 1.10x\n");
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_overhead_table();
  return 0;
}
