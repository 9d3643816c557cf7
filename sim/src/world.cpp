#include "rhp/sim/world.h"

#include <ode/ode.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <mutex>
#include <stdexcept>

namespace rhp::sim {
namespace {

// Geom tags stored in dGeomGetData: the table, a finger, or object i (kObjectTagBase + i).
constexpr std::intptr_t kTableTag = 1;
constexpr std::intptr_t kFingerTag = 2;
constexpr std::intptr_t kObjectTagBase = 16;

double yaw_of_quaternion(const dReal* q) {
  // q = (w, x, y, z); yaw of the ZYX decomposition.
  return std::atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
}

void yaw_quaternion(double yaw, dQuaternion q) {
  q[0] = std::cos(yaw / 2.0);
  q[1] = 0.0;
  q[2] = 0.0;
  q[3] = std::sin(yaw / 2.0);
}

double wrap_angle(double a) {
  return std::remainder(a, 2.0 * M_PI);
}

}  // namespace

namespace {
std::atomic<std::uint64_t> g_ode_messages{0};

// ODE's non-fatal messages (e.g. "LCP internal error" on a degenerate contact set) are counted
// instead of printed: roll-outs would otherwise flood the terminal. The step still completes.
void count_ode_message(int /*num*/, const char* /*msg*/, va_list /*ap*/) {
  ++g_ode_messages;
}
}  // namespace

std::uint64_t ode_message_count() {
  return g_ode_messages.load();
}

void ensure_ode_ready_for_this_thread() {
  static std::once_flag init_once;
  std::call_once(init_once, [] {
    dInitODE2(0);
    dSetMessageHandler(&count_ode_message);
  });
  thread_local bool allocated = false;
  if (!allocated) {
    dAllocateODEDataForThread(dAllocateMaskAll);
    allocated = true;
  }
}

struct World::Impl : WorldScalarState {
  const WorldConfig* config = nullptr;
  dWorldID world = nullptr;
  dSpaceID space = nullptr;
  dJointGroupID contacts = nullptr;
  dThreadingImplementationID threading = nullptr;
  dGeomID table = nullptr;
  std::vector<dBodyID> bodies;
  std::vector<dGeomID> geoms;
  std::vector<double> rest_height;  ///< centre height of each object resting upright
  std::vector<double> friction;
  dBodyID gripper = nullptr;
  dGeomID finger_left = nullptr;
  dGeomID finger_right = nullptr;
  std::vector<dGeomID> canonical_geom_order;  ///< every geom of the space, in creation order
  dJointID weld = nullptr;

  ~Impl() {
    if (weld != nullptr) dJointDestroy(weld);
    if (contacts != nullptr) dJointGroupDestroy(contacts);
    if (space != nullptr) dSpaceDestroy(space);  // destroys the geoms it holds
    if (world != nullptr) {
      dWorldSetStepThreadingImplementation(world, nullptr, nullptr);
      dWorldDestroy(world);  // destroys bodies and joints
    }
    if (threading != nullptr) dThreadingFreeImplementation(threading);
  }

  static void near_callback(void* data, dGeomID a, dGeomID b) {
    static_cast<Impl*>(data)->collide(a, b);
  }

  void collide(dGeomID a, dGeomID b) {
    const auto tag_a = reinterpret_cast<std::intptr_t>(dGeomGetData(a));
    const auto tag_b = reinterpret_cast<std::intptr_t>(dGeomGetData(b));
    const bool finger_a = tag_a == kFingerTag;
    const bool finger_b = tag_b == kFingerTag;
    if (finger_a && finger_b) return;
    // The kinematic gripper never touches the static table (it moves above it).
    if ((finger_a || finger_b) && (tag_a == kTableTag || tag_b == kTableTag)) return;
    if (grasped >= 0) {
      const std::intptr_t grasped_tag = kObjectTagBase + grasped;
      if ((finger_a && tag_b == grasped_tag) || (finger_b && tag_a == grasped_tag)) return;
    }
    const double mu_a = surface_friction(tag_a);
    const double mu_b = surface_friction(tag_b);
    constexpr int kMaxContacts = 8;
    dContactGeom contact_geoms[kMaxContacts];
    const int max_contacts = std::clamp(config->max_contacts, 1, kMaxContacts);
    const int n = dCollide(a, b, max_contacts, contact_geoms, sizeof(dContactGeom));
    dBodyID body_a = dGeomGetBody(a);
    dBodyID body_b = dGeomGetBody(b);
    for (int i = 0; i < n; ++i) {
      dContact contact{};
      contact.surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
      contact.surface.mu = std::sqrt(mu_a * mu_b);
      contact.surface.soft_erp = config->contact_erp;
      contact.surface.soft_cfm = config->contact_cfm;
      contact.geom = contact_geoms[i];
      dJointID joint = dJointCreateContact(world, contacts, &contact);
      dJointAttach(joint, body_a, body_b);
    }
  }

  double surface_friction(std::intptr_t tag) const {
    if (tag == kTableTag) return config->table_friction;
    if (tag == kFingerTag) return 0.6;
    return friction[static_cast<std::size_t>(tag - kObjectTagBase)];
  }

  /// Places the kinematic gripper at the stored pose, moving with the given planar velocity.
  void place_gripper(double vx, double vy, double wz) {
    const GripperConfig& g = config->gripper;
    dBodySetPosition(gripper, gripper_x, gripper_y, g.finger_clearance + g.finger_height / 2.0);
    dQuaternion q;
    yaw_quaternion(gripper_yaw, q);
    dBodySetQuaternion(gripper, q);
    dBodySetLinearVel(gripper, vx, vy, 0.0);
    dBodySetAngularVel(gripper, 0.0, 0.0, wz);
  }

  void place_fingers() {
    const double offset = jaw_gap / 2.0 + config->gripper.finger_width / 2.0;
    dGeomSetOffsetPosition(finger_left, 0.0, offset, 0.0);
    dGeomSetOffsetPosition(finger_right, 0.0, -offset, 0.0);
  }

  void raw_step() {
    dSpaceCollide(space, this, &near_callback);
    dWorldStep(world, config->step_s);
    dJointGroupEmpty(contacts);
    sim_time_s += config->step_s;
    ++steps;
  }

  bool objects_at_rest() const {
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      if (static_cast<int>(i) == grasped) continue;
      const dReal* v = dBodyGetLinearVel(bodies[i]);
      const dReal* w = dBodyGetAngularVel(bodies[i]);
      if (std::hypot(v[0], v[1], v[2]) > config->settle_linear_speed) return false;
      if (std::hypot(w[0], w[1], w[2]) > config->settle_angular_speed) return false;
    }
    return true;
  }

  /// Object `index`'s centre in the gripper frame.
  void object_in_gripper_frame(int index, double& lx, double& ly) const {
    const dReal* p = dBodyGetPosition(bodies[static_cast<std::size_t>(index)]);
    const double dx = p[0] - gripper_x;
    const double dy = p[1] - gripper_y;
    const double c = std::cos(gripper_yaw);
    const double s = std::sin(gripper_yaw);
    lx = c * dx + s * dy;
    ly = -s * dx + c * dy;
  }

  void attach_weld(int index) {
    weld = dJointCreateFixed(world, nullptr);
    dJointAttach(weld, gripper, bodies[static_cast<std::size_t>(index)]);
    dJointSetFixed(weld);
    grasped = index;
  }

  void release_weld() {
    if (weld != nullptr) dJointDestroy(weld);
    weld = nullptr;
    grasped = -1;
  }
};

World::World(const Task& task, const WorldConfig& config)
    : task_(task), config_(config), impl_(std::make_unique<Impl>()) {
  ensure_ode_ready_for_this_thread();
  if (task_.objects.empty()) throw std::invalid_argument("World: task has no objects");
  Impl& w = *impl_;
  w.config = &config_;
  w.world = dWorldCreate();
  w.threading = dThreadingAllocateSelfThreadedImplementation();
  dWorldSetStepThreadingImplementation(w.world, dThreadingImplementationGetFunctions(w.threading),
                                       w.threading);
  dWorldSetGravity(w.world, 0.0, 0.0, -config_.gravity);
  dWorldSetAutoDisableFlag(w.world, 0);
  dWorldSetERP(w.world, 0.2);
  dWorldSetCFM(w.world, 1e-6);
  w.space = dSimpleSpaceCreate(nullptr);
  w.contacts = dJointGroupCreate(0);

  w.table =
      dCreateBox(w.space, config_.table_size_x, config_.table_size_y, config_.table_thickness);
  dGeomSetPosition(w.table, 0.0, 0.0, -config_.table_thickness / 2.0);
  dGeomSetData(w.table, reinterpret_cast<void*>(kTableTag));

  for (std::size_t i = 0; i < task_.objects.size(); ++i) {
    const ObjectSpec& spec = task_.objects[i];
    dBodyID body = dBodyCreate(w.world);
    dMass mass;
    dGeomID geom = nullptr;
    if (spec.shape == ShapeKind::kBox) {
      dMassSetBoxTotal(&mass, spec.mass_kg, spec.size_x, spec.size_y, spec.height);
      geom = dCreateBox(w.space, spec.size_x, spec.size_y, spec.height);
    } else {
      const double radius = spec.size_x / 2.0;
      dMassSetCylinderTotal(&mass, spec.mass_kg, 3, radius, spec.height);
      geom = dCreateCylinder(w.space, radius, spec.height);
    }
    dBodySetMass(body, &mass);
    dGeomSetBody(geom, body);
    dGeomSetData(geom, reinterpret_cast<void*>(kObjectTagBase + static_cast<std::intptr_t>(i)));
    dBodySetPosition(body, spec.x, spec.y, spec.height / 2.0);
    dQuaternion q;
    yaw_quaternion(spec.yaw, q);
    dBodySetQuaternion(body, q);
    w.bodies.push_back(body);
    w.geoms.push_back(geom);
    w.rest_height.push_back(spec.height / 2.0);
    w.friction.push_back(spec.friction);
  }

  const GripperConfig& g = config_.gripper;
  w.gripper = dBodyCreate(w.world);
  dBodySetKinematic(w.gripper);
  w.finger_left = dCreateBox(w.space, g.finger_length, g.finger_width, g.finger_height);
  w.finger_right = dCreateBox(w.space, g.finger_length, g.finger_width, g.finger_height);
  for (dGeomID finger : {w.finger_left, w.finger_right}) {
    dGeomSetBody(finger, w.gripper);
    dGeomSetData(finger, reinterpret_cast<void*>(kFingerTag));
  }
  w.canonical_geom_order.push_back(w.table);
  w.canonical_geom_order.insert(w.canonical_geom_order.end(), w.geoms.begin(), w.geoms.end());
  w.canonical_geom_order.push_back(w.finger_left);
  w.canonical_geom_order.push_back(w.finger_right);
  w.gripper_x = task_.gripper_x;
  w.gripper_y = task_.gripper_y;
  w.gripper_yaw = task_.gripper_yaw;
  w.jaw_gap = g.jaw_open_gap;
  w.place_gripper(0.0, 0.0, 0.0);
  w.place_fingers();
}

World::~World() = default;

std::uint64_t World::total_steps() const {
  return impl_->steps;
}

void World::step(int steps) {
  ensure_ode_ready_for_this_thread();
  impl_->place_gripper(0.0, 0.0, 0.0);
  for (int i = 0; i < steps; ++i) impl_->raw_step();
}

ActionResult World::execute(const Action& action) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  const WorldConfig& cfg = config_;
  ActionResult result;
  const std::uint64_t steps_before = w.steps;

  // 1. Straight-line motion from the current pose, expressed in the gripper's start frame.
  const double c = std::cos(w.gripper_yaw);
  const double s = std::sin(w.gripper_yaw);
  const double x0 = w.gripper_x;
  const double y0 = w.gripper_y;
  const double yaw0 = w.gripper_yaw;
  double x1 = x0 + c * action.dx - s * action.dy;
  double y1 = y0 + s * action.dx + c * action.dy;
  const double limit_x = cfg.table_size_x / 2.0 + cfg.gripper.workspace_margin;
  const double limit_y = cfg.table_size_y / 2.0 + cfg.gripper.workspace_margin;
  if (std::abs(x1) > limit_x || std::abs(y1) > limit_y) {
    result.workspace_clamped = true;
    x1 = std::clamp(x1, -limit_x, limit_x);
    y1 = std::clamp(y1, -limit_y, limit_y);
  }
  const double distance = std::hypot(x1 - x0, y1 - y0);
  const double duration =
      std::max(distance / cfg.max_linear_speed, std::abs(action.dyaw) / cfg.max_angular_speed);
  const int motion_steps = static_cast<int>(std::ceil(duration / cfg.step_s - 1e-9));
  if (motion_steps > 0) {
    const double motion_time = motion_steps * cfg.step_s;
    const double vx = (x1 - x0) / motion_time;
    const double vy = (y1 - y0) / motion_time;
    const double wz = action.dyaw / motion_time;
    for (int k = 0; k < motion_steps; ++k) {
      const double f = static_cast<double>(k) / motion_steps;
      w.gripper_x = x0 + f * (x1 - x0);
      w.gripper_y = y0 + f * (y1 - y0);
      w.gripper_yaw = yaw0 + f * action.dyaw;
      w.place_gripper(vx, vy, wz);
      w.raw_step();
    }
  }
  w.gripper_x = x1;
  w.gripper_y = y1;
  w.gripper_yaw = wrap_angle(yaw0 + action.dyaw);
  w.place_gripper(0.0, 0.0, 0.0);

  // 2. Jaw command: the fingers move at jaw_speed; closing on an object between the fingers
  //    grasps it (it is centred between the jaws, lifted and welded to the gripper).
  const GripperConfig& g = cfg.gripper;
  double target_gap = w.jaw_gap;
  int grasp_candidate = -1;
  if (action.jaw == JawCommand::kClose && !w.jaw_closed) {
    double best_offset = 1e9;
    for (int i = 0; i < static_cast<int>(w.bodies.size()); ++i) {
      if (is_dropped(i)) continue;
      double lx = 0.0;
      double ly = 0.0;
      w.object_in_gripper_frame(i, lx, ly);
      const ObjectSpec& spec = task_.objects[static_cast<std::size_t>(i)];
      double half_width = spec.size_x / 2.0;  // cylinder: radius
      if (spec.shape == ShapeKind::kBox) {
        const dReal* q = dBodyGetQuaternion(w.bodies[static_cast<std::size_t>(i)]);
        const double rel = yaw_of_quaternion(q) - w.gripper_yaw;
        half_width = std::abs(spec.size_x / 2.0 * std::sin(rel)) +
                     std::abs(spec.size_y / 2.0 * std::cos(rel));
      }
      const bool between_tips = std::abs(lx) <= g.finger_length / 2.0 + 0.01;
      const bool fits = std::abs(ly) + half_width <= w.jaw_gap / 2.0 + 0.002;
      if (between_tips && fits && std::abs(ly) < best_offset) {
        best_offset = std::abs(ly);
        grasp_candidate = i;
        target_gap = std::max(2.0 * half_width + 0.002, g.jaw_closed_gap);
      }
    }
    if (grasp_candidate < 0) target_gap = g.jaw_closed_gap;
    w.jaw_closed = true;
  } else if (action.jaw == JawCommand::kOpen && w.jaw_closed) {
    w.release_weld();
    target_gap = g.jaw_open_gap;
    w.jaw_closed = false;
  }
  if (target_gap != w.jaw_gap) {
    if (grasp_candidate >= 0) w.grasped = grasp_candidate;  // no finger contacts while closing
    const double per_step = g.jaw_speed * cfg.step_s;
    const int jaw_steps =
        static_cast<int>(std::ceil(std::abs(target_gap - w.jaw_gap) / per_step - 1e-9));
    const double start_gap = w.jaw_gap;
    for (int k = 1; k <= jaw_steps; ++k) {
      w.jaw_gap = start_gap + (target_gap - start_gap) * k / jaw_steps;
      w.place_fingers();
      w.raw_step();
    }
    w.jaw_gap = target_gap;
    w.place_fingers();
  }
  if (grasp_candidate >= 0) {
    dBodyID body = w.bodies[static_cast<std::size_t>(grasp_candidate)];
    double lx = 0.0;
    double ly = 0.0;
    w.object_in_gripper_frame(grasp_candidate, lx, ly);
    const double c1 = std::cos(w.gripper_yaw);
    const double s1 = std::sin(w.gripper_yaw);
    const double cx = w.gripper_x + c1 * lx;
    const double cy = w.gripper_y + s1 * lx;
    const double rest = w.rest_height[static_cast<std::size_t>(grasp_candidate)];
    dBodySetPosition(body, cx, cy, rest + g.grasp_lift);
    const dReal* q = dBodyGetQuaternion(body);
    dQuaternion upright;
    yaw_quaternion(yaw_of_quaternion(q), upright);
    dBodySetQuaternion(body, upright);
    dBodySetLinearVel(body, 0.0, 0.0, 0.0);
    dBodySetAngularVel(body, 0.0, 0.0, 0.0);
    w.attach_weld(grasp_candidate);
    result.grasped = true;
  }

  // 3. Settle: at least settle_min_s, then until every free object is at rest or settle_max_s.
  const int min_steps = static_cast<int>(std::ceil(cfg.settle_min_s / cfg.step_s - 1e-9));
  const int max_steps =
      std::max(min_steps, static_cast<int>(std::ceil(cfg.settle_max_s / cfg.step_s - 1e-9)));
  for (int k = 0; k < max_steps; ++k) {
    w.raw_step();
    if (k + 1 >= min_steps && w.objects_at_rest()) {
      result.settled = true;
      break;
    }
  }
  result.steps = static_cast<int>(w.steps - steps_before);
  return result;
}

WorldSnapshot World::snapshot() const {
  const Impl& w = *impl_;
  WorldSnapshot snap;
  snap.objects.resize(w.bodies.size());
  for (std::size_t i = 0; i < w.bodies.size(); ++i) {
    const dReal* p = dBodyGetPosition(w.bodies[i]);
    const dReal* q = dBodyGetQuaternion(w.bodies[i]);
    const dReal* v = dBodyGetLinearVel(w.bodies[i]);
    const dReal* a = dBodyGetAngularVel(w.bodies[i]);
    auto& b = snap.objects[i];
    b.position = {p[0], p[1], p[2]};
    b.quaternion = {q[0], q[1], q[2], q[3]};
    b.linear_velocity = {v[0], v[1], v[2]};
    b.angular_velocity = {a[0], a[1], a[2]};
  }
  static_cast<WorldScalarState&>(snap) = w;
  return snap;
}

void World::restore(const WorldSnapshot& snap) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  if (snap.objects.size() != w.bodies.size())
    throw std::invalid_argument("World::restore: snapshot has " +
                                std::to_string(snap.objects.size()) + " objects, world has " +
                                std::to_string(w.bodies.size()));
  w.release_weld();
  dJointGroupEmpty(w.contacts);
  // Put the space's geoms back into one canonical order: ODE's simple space moves a geom to the
  // front of its list when it becomes dirty, so the order (and with it the order of contact rows
  // in the LCP) would otherwise depend on the world's history.
  for (dGeomID geom : w.canonical_geom_order) {
    dSpaceRemove(w.space, geom);
    dSpaceAdd(w.space, geom);
  }
  for (std::size_t i = 0; i < w.bodies.size(); ++i) {
    const auto& b = snap.objects[i];
    dBodySetPosition(w.bodies[i], b.position[0], b.position[1], b.position[2]);
    const dQuaternion q = {b.quaternion[0], b.quaternion[1], b.quaternion[2], b.quaternion[3]};
    dBodySetQuaternion(w.bodies[i], q);
    dBodySetLinearVel(w.bodies[i], b.linear_velocity[0], b.linear_velocity[1],
                      b.linear_velocity[2]);
    dBodySetAngularVel(w.bodies[i], b.angular_velocity[0], b.angular_velocity[1],
                       b.angular_velocity[2]);
    dBodySetForce(w.bodies[i], 0.0, 0.0, 0.0);
    dBodySetTorque(w.bodies[i], 0.0, 0.0, 0.0);
    dBodyEnable(w.bodies[i]);
  }
  static_cast<WorldScalarState&>(w) = snap;
  w.grasped = -1;  // re-established with its weld below
  w.place_gripper(0.0, 0.0, 0.0);
  w.place_fingers();
  if (snap.grasped >= 0) w.attach_weld(snap.grasped);
}

bool World::is_dropped(int index) const {
  const Impl& w = *impl_;
  const dReal* p = dBodyGetPosition(w.bodies[static_cast<std::size_t>(index)]);
  if (std::abs(p[0]) > config_.table_size_x / 2.0 || std::abs(p[1]) > config_.table_size_y / 2.0)
    return true;
  return p[2] < w.rest_height[static_cast<std::size_t>(index)] - config_.drop_depth &&
         index != w.grasped;
}

bool World::any_dropped() const {
  for (int i = 0; i < static_cast<int>(impl_->bodies.size()); ++i)
    if (is_dropped(i)) return true;
  return false;
}

bool World::target_in_region() const {
  const dReal* p = dBodyGetPosition(impl_->bodies[Task::kTargetIndex]);
  return std::hypot(p[0] - task_.region_x, p[1] - task_.region_y) <= task_.region_radius &&
         !is_dropped(Task::kTargetIndex);
}

SceneState World::scene_state() const {
  SceneState out;
  scene_state(out);
  return out;
}

void World::scene_state(SceneState& out) const {
  const Impl& w = *impl_;
  out.table_size_x = config_.table_size_x;
  out.table_size_y = config_.table_size_y;
  out.region_x = task_.region_x;
  out.region_y = task_.region_y;
  out.region_radius = task_.region_radius;
  out.finger_length = config_.gripper.finger_length;
  out.finger_width = config_.gripper.finger_width;
  out.objects.resize(w.bodies.size());
  for (std::size_t i = 0; i < w.bodies.size(); ++i) {
    const ObjectSpec& spec = task_.objects[i];
    const dReal* p = dBodyGetPosition(w.bodies[i]);
    SceneObject& o = out.objects[i];
    o.shape = spec.shape;
    o.size_x = spec.size_x;
    o.size_y = spec.size_y;
    o.height = spec.height;
    o.x = p[0];
    o.y = p[1];
    o.z = p[2];
    o.yaw = yaw_of_quaternion(dBodyGetQuaternion(w.bodies[i]));
    o.is_target = static_cast<int>(i) == Task::kTargetIndex;
    o.dropped = is_dropped(static_cast<int>(i));
  }
  out.gripper.x = w.gripper_x;
  out.gripper.y = w.gripper_y;
  out.gripper.yaw = w.gripper_yaw;
  out.gripper.jaw_gap = w.jaw_gap;
  out.gripper.jaw_closed = w.jaw_closed;
  out.gripper.grasped = w.grasped;
}

}  // namespace rhp::sim
