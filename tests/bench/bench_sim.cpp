// Simulator benchmarks: simulated actions per second per core, ODE steps per second, cost against
// the number of objects (1..5), and the overhead of the World/task layer over a raw ODE loop that
// steps the same scene the same way — printed as a ratio of medians measured side by side.
//
//   build/bin/bench_sim                      # all benchmarks, then the overhead table
//   build/bin/bench_sim --benchmark_filter=Action --benchmark_repetitions=5
#include <benchmark/benchmark.h>
#include <ode/ode.h>

#include <algorithm>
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
/// its jaw open: a push of 15 cm moves into the row (the scene one action's cost was measured on).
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
  t.gripper_y = 0.0;
  return t;
}

const Action kPush{0.15, 0.0, 0.0, JawCommand::kKeep};

void BM_WorldAction(benchmark::State& state) {
  const WorldConfig config;
  World world(row_task(static_cast<int>(state.range(0))), config);
  const rhp::sim::WorldSnapshot start = world.snapshot();
  std::int64_t steps = 0;
  for (auto _ : state) {
    world.restore(start);
    steps += world.execute(kPush).steps;
  }
  state.counters["actions/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
  state.counters["steps/action"] =
      static_cast<double>(steps) / static_cast<double>(state.iterations());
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

/// The baseline: the same scene built and stepped with raw ODE calls only (no World layer).
class RawOdeScene {
 public:
  RawOdeScene(const Task& task, const WorldConfig& c) : config_(c) {
    rhp::sim::ensure_ode_ready_for_this_thread();
    world_ = dWorldCreate();
    threading_ = dThreadingAllocateSelfThreadedImplementation();
    dWorldSetStepThreadingImplementation(world_, dThreadingImplementationGetFunctions(threading_),
                                         threading_);
    dWorldSetGravity(world_, 0, 0, -c.gravity);
    dWorldSetAutoDisableFlag(world_, 0);
    dWorldSetERP(world_, 0.2);
    dWorldSetCFM(world_, 1e-6);
    space_ = dSimpleSpaceCreate(nullptr);
    contacts_ = dJointGroupCreate(0);
    dGeomID table = dCreateBox(space_, c.table_size_x, c.table_size_y, c.table_thickness);
    dGeomSetPosition(table, 0, 0, -c.table_thickness / 2);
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
      dBodySetPosition(body, o.x, o.y, o.height / 2);
      bodies_.push_back(body);
    }
    gripper_ = dBodyCreate(world_);
    dBodySetKinematic(gripper_);
    const auto& g = c.gripper;
    for (double side : {1.0, -1.0}) {
      dGeomID finger = dCreateBox(space_, g.finger_length, g.finger_width, g.finger_height);
      dGeomSetBody(finger, gripper_);
      dGeomSetOffsetPosition(finger, 0, side * (g.jaw_open_gap + g.finger_width) / 2, 0);
      fingers_.push_back(finger);
    }
    gripper_x_ = task.gripper_x;
    gripper_y_ = task.gripper_y;
    for (dBodyID b : bodies_)
      start_.push_back({dBodyGetPosition(b)[0], dBodyGetPosition(b)[1], dBodyGetPosition(b)[2]});
  }
  ~RawOdeScene() {
    dJointGroupDestroy(contacts_);
    dSpaceDestroy(space_);
    dWorldSetStepThreadingImplementation(world_, nullptr, nullptr);
    dWorldDestroy(world_);
    dThreadingFreeImplementation(threading_);
  }
  void reset() {
    for (std::size_t i = 0; i < bodies_.size(); ++i) {
      dBodySetPosition(bodies_[i], start_[i][0], start_[i][1], start_[i][2]);
      const dQuaternion q = {1, 0, 0, 0};
      dBodySetQuaternion(bodies_[i], q);
      dBodySetLinearVel(bodies_[i], 0, 0, 0);
      dBodySetAngularVel(bodies_[i], 0, 0, 0);
    }
  }
  /// `steps` steps, the gripper moving along +x at `speed` for the first `moving_steps`.
  void run(int steps, int moving_steps, double speed) {
    const double z = config_.gripper.finger_clearance + config_.gripper.finger_height / 2;
    double x = gripper_x_;
    for (int k = 0; k < steps; ++k) {
      const double v = k < moving_steps ? speed : 0.0;
      dBodySetPosition(gripper_, x, gripper_y_, z);
      dBodySetLinearVel(gripper_, v, 0, 0);
      dSpaceCollide(space_, this, &RawOdeScene::near_callback);
      dWorldStep(world_, config_.step_s);
      dJointGroupEmpty(contacts_);
      x += v * config_.step_s;
    }
  }

 private:
  static void near_callback(void* data, dGeomID a, dGeomID b) {
    auto* self = static_cast<RawOdeScene*>(data);
    dBodyID ba = dGeomGetBody(a);
    dBodyID bb = dGeomGetBody(b);
    if (ba == bb) return;
    if ((ba == self->gripper_ && bb == nullptr) || (bb == self->gripper_ && ba == nullptr)) return;
    dContactGeom geoms[8];
    const int n = dCollide(a, b, self->config_.max_contacts, geoms, sizeof(dContactGeom));
    for (int i = 0; i < n; ++i) {
      dContact contact{};
      contact.surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
      contact.surface.mu = 0.5;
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
  dBodyID gripper_ = nullptr;
  std::vector<dBodyID> bodies_;
  std::vector<dGeomID> fingers_;
  std::vector<std::array<double, 3>> start_;
  double gripper_x_ = 0.0;
  double gripper_y_ = 0.0;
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
  for (int objects = 1; objects <= 5; ++objects) {
    const Task task = row_task(objects);
    World world(task, config);
    RawOdeScene raw(task, config);
    const rhp::sim::WorldSnapshot start = world.snapshot();
    world.restore(start);
    const int steps = world.execute(kPush).steps;
    const int moving =
        static_cast<int>(std::ceil(kPush.dx / config.max_linear_speed / config.step_s - 1e-9));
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
        raw.run(steps, moving, config.max_linear_speed);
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
