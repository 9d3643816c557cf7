#include "rhp/sim/world.h"

#include <ode/ode.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <functional>
#include <mutex>
#include <stdexcept>

namespace rhp::sim {
namespace {

// Geom tags stored in dGeomGetData: the table, a finger, or object i (kObjectTagBase + i).
constexpr std::intptr_t kTableTag = 1;
constexpr std::intptr_t kLeftFingerTag = 2;
constexpr std::intptr_t kRightFingerTag = 3;
constexpr std::intptr_t kObjectTagBase = 16;

bool is_finger(std::intptr_t tag) {
  return tag == kLeftFingerTag || tag == kRightFingerTag;
}

// Tool control. The motors are velocity servos: each step they are asked for the reference
// velocity plus a correction of the position error (gain 0.5 per step), within the force limits.
// Height, roll and pitch are held with forces far above anything the task produces.
constexpr double kTrackingGainPerStep = 0.5;
constexpr double kHoldForceN = 500.0;
constexpr double kHoldTorqueNm = 50.0;
constexpr double kFingerHoldForceN = 200.0;
// The tool is short of its target after a motion by more than this: it stalled (m, rad).
constexpr double kStallDistance = 0.01;
constexpr double kStallYaw = 0.05;
// A jaw motion ends when both fingers move slower than this share of their commanded speed.
constexpr double kJawStallShare = 0.1;
// A close that ends within this of the closed gap closed on nothing (m).
constexpr double kMinGraspGap = 0.003;
// Contacts correct penetration at most this fast (m/s): observed poses (with noise) may overlap by
// millimetres, and must not shoot objects apart when a root is built from them.
constexpr double kMaxCorrectingVel = 0.05;
constexpr double kFingerFriction = 0.6;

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

/// Height of the palm's and the fingers' centres above the table top.
double tool_height(const GripperConfig& g) {
  return g.finger_clearance + g.finger_height / 2.0;
}

/// The tool's bodies (palm, left finger, right finger) at a planar pose and jaw gap, at rest.
void place_tool(const GripperConfig& g, double x, double y, double yaw, double gap,
                std::array<WorldSnapshot::Body, 3>& out) {
  dQuaternion q;
  yaw_quaternion(yaw, q);
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  const double offset = gap / 2.0 + g.finger_width / 2.0;
  const double lateral[3] = {0.0, offset, -offset};
  const double z = tool_height(g);
  for (std::size_t b = 0; b < 3; ++b) {
    out[b].position = {x - s * lateral[b], y + c * lateral[b], z};
    out[b].quaternion = {q[0], q[1], q[2], q[3]};
    out[b].linear_velocity = {0.0, 0.0, 0.0};
    out[b].angular_velocity = {0.0, 0.0, 0.0};
  }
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
  enum class FingerMode { kOpen, kClose, kHold };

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
  std::vector<char> is_cylinder;
  dBodyID palm = nullptr;
  std::array<dBodyID, 2> finger_body{};  ///< left (+y), right (-y)
  std::array<dGeomID, 2> finger_geom{};
  std::array<dJointID, 2> slider{};
  dJointID lmotor = nullptr;
  dJointID amotor = nullptr;
  std::vector<dGeomID> canonical_geom_order;  ///< every geom of the space, in creation order
  dJointID grasp_joint = nullptr;

  // Per step (not state: recomputed every step from the scalar state and the action phase).
  double feedforward_vx = 0.0;
  double feedforward_vy = 0.0;
  double feedforward_wz = 0.0;
  FingerMode finger_mode = FingerMode::kOpen;
  std::array<std::vector<char>, 2> touching;  ///< finger f touched object i in the last step

  ~Impl() {
    if (grasp_joint != nullptr) dJointDestroy(grasp_joint);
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
    const bool finger_a = is_finger(tag_a);
    const bool finger_b = is_finger(tag_b);
    if (finger_a && finger_b) return;
    // The fingers move above the table top (finger_clearance) and never touch it.
    if ((finger_a || finger_b) && (tag_a == kTableTag || tag_b == kTableTag)) return;
    if (grasped >= 0) {
      // The grasped object is held by the palm: the fingers' contacts with it would only fight
      // the hold.
      const std::intptr_t grasped_tag = kObjectTagBase + grasped;
      if ((finger_a && tag_b == grasped_tag) || (finger_b && tag_a == grasped_tag)) return;
    }
    const double mu_a = surface_friction(tag_a);
    const double mu_b = surface_friction(tag_b);
    constexpr int kMaxContacts = 8;
    dContactGeom contact_geoms[kMaxContacts];
    int max_contacts = std::clamp(config->max_contacts, 1, kMaxContacts);
    // A cylinder standing on the table rocks on its rim with 4 contact points and never comes to
    // rest (ODE's cylinder-box collider); its full rim support takes 8.
    const std::intptr_t on_table = tag_a == kTableTag ? tag_b : tag_b == kTableTag ? tag_a : -1;
    if (on_table >= kObjectTagBase &&
        is_cylinder[static_cast<std::size_t>(on_table - kObjectTagBase)])
      max_contacts = kMaxContacts;
    const int n = dCollide(a, b, max_contacts, contact_geoms, sizeof(dContactGeom));
    if (n == 0) return;
    if (finger_a || finger_b) {
      const std::intptr_t finger_tag = finger_a ? tag_a : tag_b;
      const std::intptr_t touched = finger_a ? tag_b : tag_a;
      if (touched >= kObjectTagBase)
        touching[finger_tag == kLeftFingerTag ? 0 : 1]
                [static_cast<std::size_t>(touched - kObjectTagBase)] = 1;
    }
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
    if (is_finger(tag)) return kFingerFriction;
    return friction[static_cast<std::size_t>(tag - kObjectTagBase)];
  }

  // --- The tool's actual state -----------------------------------------------------------------

  void palm_pose(double& x, double& y, double& yaw) const {
    const dReal* p = dBodyGetPosition(palm);
    x = p[0];
    y = p[1];
    yaw = yaw_of_quaternion(dBodyGetQuaternion(palm));
  }

  /// Finger f's centre along the palm's closing (y) axis, in the palm frame.
  double finger_offset(int f) const {
    dVector3 local;
    const dReal* p = dBodyGetPosition(finger_body[static_cast<std::size_t>(f)]);
    dBodyGetPosRelPoint(palm, p[0], p[1], p[2], local);
    return local[1];
  }

  double actual_jaw_gap() const {
    return finger_offset(0) - finger_offset(1) - config->gripper.finger_width;
  }

  // --- Control, applied before every step ------------------------------------------------------

  void apply_controls() {
    const GripperConfig& g = config->gripper;
    const double k = kTrackingGainPerStep / config->step_s;
    double x = 0.0;
    double y = 0.0;
    double yaw = 0.0;
    palm_pose(x, y, yaw);
    double vx = feedforward_vx + k * (gripper_x - x);
    double vy = feedforward_vy + k * (gripper_y - y);
    const double v_limit = 2.0 * config->max_linear_speed;
    const double v = std::hypot(vx, vy);
    if (v > v_limit) {
      vx *= v_limit / v;
      vy *= v_limit / v;
    }
    const double w_limit = 2.0 * config->max_angular_speed;
    const double wz =
        std::clamp(feedforward_wz + k * wrap_angle(gripper_yaw - yaw), -w_limit, w_limit);
    const double vz = k * (tool_height(g) - dBodyGetPosition(palm)[2]);
    // The planar force limit holds along the motion: axis 0 points along the commanded velocity.
    const double heading = v > 1e-9 ? std::atan2(vy, vx) : yaw;
    const double ch = std::cos(heading);
    const double sh = std::sin(heading);
    dJointSetLMotorAxis(lmotor, 0, 0, ch, sh, 0.0);
    dJointSetLMotorAxis(lmotor, 1, 0, -sh, ch, 0.0);
    dJointSetLMotorParam(lmotor, dParamVel, ch * vx + sh * vy);
    dJointSetLMotorParam(lmotor, dParamVel2, -sh * vx + ch * vy);
    dJointSetLMotorParam(lmotor, dParamVel3, vz);
    // Keep the palm upright: rotate its z axis u back onto +z (angular velocity k * u x z).
    const dReal* r = dBodyGetRotation(palm);
    dJointSetAMotorParam(amotor, dParamVel, k * r[6]);
    dJointSetAMotorParam(amotor, dParamVel2, -k * r[2]);
    dJointSetAMotorParam(amotor, dParamVel3, wz);
    // Fingers: ODE measures a slider's position as body 1 (the palm) relative to body 2 (the
    // finger) along the axis, so the left finger closing towards -y increases its position; 0 is
    // the open jaw. Each servos to its open or closed position at up to jaw_speed / 2 with
    // grip_force, so a finger stopped by an object squeezes it with grip_force.
    const double half_speed = g.jaw_speed / 2.0;
    const double travel = (g.jaw_open_gap - g.jaw_closed_gap) / 2.0;
    for (int f = 0; f < 2; ++f) {
      const double closing = f == 0 ? 1.0 : -1.0;
      const double position = dJointGetSliderPosition(slider[static_cast<std::size_t>(f)]);
      double vel = 0.0;
      double fmax = g.grip_force;
      switch (finger_mode) {
        case FingerMode::kOpen:
          vel = std::clamp(k * (0.0 - position), -half_speed, half_speed);
          break;
        case FingerMode::kClose:
          vel = std::clamp(k * (closing * travel - position), -half_speed, half_speed);
          break;
        case FingerMode::kHold:
          fmax = kFingerHoldForceN;
          break;
      }
      dJointSetSliderParam(slider[static_cast<std::size_t>(f)], dParamVel, vel);
      dJointSetSliderParam(slider[static_cast<std::size_t>(f)], dParamFMax, fmax);
    }
  }

  void raw_step() {
    apply_controls();
    for (auto& t : touching) std::fill(t.begin(), t.end(), 0);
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

  /// The grasp holds the object in the plane (x, y and every rotation fixed to the palm) but leaves
  /// it free vertically, so its weight rests on the table and table friction acts on it while it
  /// is carried: a slider joint along the vertical.
  void attach_grasp(int index) {
    grasp_joint = dJointCreateSlider(world, nullptr);
    dJointAttach(grasp_joint, palm, bodies[static_cast<std::size_t>(index)]);
    dJointSetSliderAxis(grasp_joint, 0.0, 0.0, 1.0);
    grasped = index;
  }

  void release_grasp() {
    if (grasp_joint != nullptr) dJointDestroy(grasp_joint);
    grasp_joint = nullptr;
    grasped = -1;
  }

  /// Both fingers moving slower than a share of their speed (stopped on an object or at the
  /// end stop).
  bool fingers_slow() const {
    const double half_speed = config->gripper.jaw_speed / 2.0;
    const double rate_left = std::abs(dJointGetSliderPositionRate(slider[0]));
    const double rate_right = std::abs(dJointGetSliderPositionRate(slider[1]));
    return rate_left < kJawStallShare * half_speed && rate_right < kJawStallShare * half_speed;
  }

  /// At the end of a close: grasps the first object both fingers touch, if they stopped on it
  /// (not closed past it). True if an object was grasped.
  bool grasp_if_held(const std::function<bool(int)>& dropped) {
    if (actual_jaw_gap() <= config->gripper.jaw_closed_gap + kMinGraspGap) return false;
    for (int i = 0; i < static_cast<int>(bodies.size()); ++i) {
      const auto index = static_cast<std::size_t>(i);
      if (touching[0][index] && touching[1][index] && !dropped(i)) {
        attach_grasp(i);
        finger_mode = FingerMode::kHold;
        return true;
      }
    }
    return false;
  }

  FingerMode finger_mode_at_rest() const {
    if (grasped >= 0) return FingerMode::kHold;
    return jaw_closed ? FingerMode::kClose : FingerMode::kOpen;
  }

  // --- Building --------------------------------------------------------------------------------

  void set_body(dBodyID body, const WorldSnapshot::Body& b) {
    dBodySetPosition(body, b.position[0], b.position[1], b.position[2]);
    const dQuaternion q = {b.quaternion[0], b.quaternion[1], b.quaternion[2], b.quaternion[3]};
    dBodySetQuaternion(body, q);
    dBodySetLinearVel(body, b.linear_velocity[0], b.linear_velocity[1], b.linear_velocity[2]);
    dBodySetAngularVel(body, b.angular_velocity[0], b.angular_velocity[1], b.angular_velocity[2]);
    dBodySetForce(body, 0.0, 0.0, 0.0);
    dBodySetTorque(body, 0.0, 0.0, 0.0);
    dBodyEnable(body);
  }

  static WorldSnapshot::Body get_body(dBodyID body) {
    WorldSnapshot::Body b;
    const dReal* p = dBodyGetPosition(body);
    const dReal* q = dBodyGetQuaternion(body);
    const dReal* v = dBodyGetLinearVel(body);
    const dReal* a = dBodyGetAngularVel(body);
    b.position = {p[0], p[1], p[2]};
    b.quaternion = {q[0], q[1], q[2], q[3]};
    b.linear_velocity = {v[0], v[1], v[2]};
    b.angular_velocity = {a[0], a[1], a[2]};
    return b;
  }

  /// Creates the palm, fingers and their joints with the jaw open at the task's initial pose.
  void build_tool(double x, double y, double yaw) {
    const GripperConfig& g = config->gripper;
    std::array<WorldSnapshot::Body, 3> pose{};
    place_tool(g, x, y, yaw, g.jaw_open_gap, pose);
    palm = dBodyCreate(world);
    dMass mass;
    dMassSetBoxTotal(&mass, g.palm_mass_kg, 0.04, g.jaw_open_gap + 2.0 * g.finger_width, 0.02);
    dBodySetMass(palm, &mass);
    dBodySetGravityMode(palm, 0);
    set_body(palm, pose[0]);
    const dReal* rot = dBodyGetRotation(palm);
    const double axis_y[3] = {rot[1], rot[5], rot[9]};  // the palm's closing axis in the world
    for (std::size_t f = 0; f < 2; ++f) {
      finger_body[f] = dBodyCreate(world);
      dMassSetBoxTotal(&mass, g.finger_mass_kg, g.finger_length, g.finger_width, g.finger_height);
      dBodySetMass(finger_body[f], &mass);
      dBodySetGravityMode(finger_body[f], 0);
      set_body(finger_body[f], pose[f + 1]);
      finger_geom[f] = dCreateBox(space, g.finger_length, g.finger_width, g.finger_height);
      dGeomSetBody(finger_geom[f], finger_body[f]);
      dGeomSetData(finger_geom[f],
                   reinterpret_cast<void*>(f == 0 ? kLeftFingerTag : kRightFingerTag));
      // Slider position 0 is the open jaw; closing, the left finger's position grows (see
      // apply_controls), the right one's shrinks.
      slider[f] = dJointCreateSlider(world, nullptr);
      dJointAttach(slider[f], palm, finger_body[f]);
      dJointSetSliderAxis(slider[f], axis_y[0], axis_y[1], axis_y[2]);
      // No joint stops: a motor leaving a stop it was pushed against gets ODE's documented one-step
      // excess force (a 2 cm jump of the finger here). The motors servo to the open and closed
      // positions instead (apply_controls).
    }
    lmotor = dJointCreateLMotor(world, nullptr);
    dJointAttach(lmotor, palm, nullptr);
    dJointSetLMotorNumAxes(lmotor, 3);
    dJointSetLMotorAxis(lmotor, 0, 0, 1.0, 0.0, 0.0);
    dJointSetLMotorAxis(lmotor, 1, 0, 0.0, 1.0, 0.0);
    dJointSetLMotorAxis(lmotor, 2, 0, 0.0, 0.0, 1.0);
    // The force limits never change: the planar ones are the cell's, height is held firmly.
    dJointSetLMotorParam(lmotor, dParamFMax, g.push_force);
    dJointSetLMotorParam(lmotor, dParamFMax2, g.push_force);
    dJointSetLMotorParam(lmotor, dParamFMax3, kHoldForceN);
    amotor = dJointCreateAMotor(world, nullptr);
    dJointAttach(amotor, palm, nullptr);
    dJointSetAMotorMode(amotor, dAMotorUser);
    dJointSetAMotorNumAxes(amotor, 3);
    dJointSetAMotorAxis(amotor, 0, 0, 1.0, 0.0, 0.0);
    dJointSetAMotorAxis(amotor, 1, 0, 0.0, 1.0, 0.0);
    dJointSetAMotorAxis(amotor, 2, 0, 0.0, 0.0, 1.0);
    dJointSetAMotorParam(amotor, dParamFMax, kHoldTorqueNm);
    dJointSetAMotorParam(amotor, dParamFMax2, kHoldTorqueNm);
    dJointSetAMotorParam(amotor, dParamFMax3, g.push_torque);
    gripper_x = x;
    gripper_y = y;
    gripper_yaw = yaw;
    jaw_gap = g.jaw_open_gap;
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
  dWorldSetContactMaxCorrectingVel(w.world, kMaxCorrectingVel);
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
    w.is_cylinder.push_back(spec.shape == ShapeKind::kCylinder ? 1 : 0);
  }
  for (auto& t : w.touching) t.assign(task_.objects.size(), 0);

  w.build_tool(task_.gripper_x, task_.gripper_y, task_.gripper_yaw);
  w.canonical_geom_order.push_back(w.table);
  w.canonical_geom_order.insert(w.canonical_geom_order.end(), w.geoms.begin(), w.geoms.end());
  w.canonical_geom_order.push_back(w.finger_geom[0]);
  w.canonical_geom_order.push_back(w.finger_geom[1]);
}

World::~World() = default;

std::uint64_t World::total_steps() const {
  return impl_->steps;
}

void World::step(int steps) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  w.feedforward_vx = w.feedforward_vy = w.feedforward_wz = 0.0;
  w.finger_mode = w.finger_mode_at_rest();
  for (int i = 0; i < steps; ++i) w.raw_step();
}

FollowResult World::follow(const scene::PlanarPose& tool_reference,
                           const scene::PlanarPose& tool_velocity, JawCommand jaw, int steps) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  const GripperConfig& g = config_.gripper;
  FollowResult result;
  w.gripper_x = tool_reference.x;
  w.gripper_y = tool_reference.y;
  w.gripper_yaw = wrap_angle(tool_reference.yaw);
  w.feedforward_vx = tool_velocity.x;
  w.feedforward_vy = tool_velocity.y;
  w.feedforward_wz = tool_velocity.yaw;
  const bool close = jaw == JawCommand::kClose && !w.jaw_closed;
  const bool open = jaw == JawCommand::kOpen && w.jaw_closed;
  if (close || open) {
    if (open && w.grasped >= 0) {
      w.release_grasp();
      result.released = true;
    }
    w.jaw_closed = close;
    w.jaw_gap = close ? g.jaw_closed_gap : g.jaw_open_gap;
    w.finger_mode = close ? Impl::FingerMode::kClose : Impl::FingerMode::kOpen;
    follow_jaw_steps_ = 0;
    follow_jaw_slow_steps_ = 0;
  } else if (follow_jaw_steps_ < 0) {
    w.finger_mode = w.finger_mode_at_rest();
  }
  // The same end of a jaw motion as in execute(): two slow steps after the first two, or the
  // travel time plus 0.1 s at 10 ms.
  const double travel = (g.jaw_open_gap - g.jaw_closed_gap) / 2.0;
  const int max_jaw_steps =
      static_cast<int>(std::ceil(travel / (g.jaw_speed / 2.0) / config_.step_s)) + 10;
  for (int k = 0; k < steps; ++k) {
    w.raw_step();
    if (follow_jaw_steps_ < 0) continue;
    follow_jaw_slow_steps_ =
        w.fingers_slow() && follow_jaw_steps_ >= 2 ? follow_jaw_slow_steps_ + 1 : 0;
    ++follow_jaw_steps_;
    if (follow_jaw_slow_steps_ >= 2 || follow_jaw_steps_ >= max_jaw_steps) {
      if (w.jaw_closed) result.grasped = w.grasp_if_held([this](int i) { return is_dropped(i); });
      if (!result.grasped) w.finger_mode = w.finger_mode_at_rest();
      follow_jaw_steps_ = -1;
    }
  }
  return result;
}

bool World::jaw_moving() const {
  return follow_jaw_steps_ >= 0;
}

bool World::objects_at_rest() const {
  return impl_->objects_at_rest();
}

ActionResult World::execute(const Action& action) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  const WorldConfig& cfg = config_;
  const GripperConfig& g = cfg.gripper;
  ActionResult result;
  const std::uint64_t steps_before = w.steps;
  w.finger_mode = w.finger_mode_at_rest();

  // 1. Straight-line motion from the tool's actual pose, expressed in its frame at the start.
  double x0 = 0.0;
  double y0 = 0.0;
  double yaw0 = 0.0;
  w.palm_pose(x0, y0, yaw0);
  const scene::PlanarPose end =
      scene::to_cell_action({x0, y0, yaw0}, action).target;  // the one frame conversion
  double x1 = end.x;
  double y1 = end.y;
  const double limit_x = cfg.table_size_x / 2.0 + g.workspace_margin;
  const double limit_y = cfg.table_size_y / 2.0 + g.workspace_margin;
  if (std::abs(x1) > limit_x || std::abs(y1) > limit_y) {
    result.workspace_clamped = true;
    x1 = std::clamp(x1, -limit_x, limit_x);
    y1 = std::clamp(y1, -limit_y, limit_y);
  }
  const double yaw1 = end.yaw;
  const double distance = std::hypot(x1 - x0, y1 - y0);
  const double duration =
      std::max(distance / cfg.max_linear_speed, std::abs(action.dyaw) / cfg.max_angular_speed);
  const int motion_steps = static_cast<int>(std::ceil(duration / cfg.step_s - 1e-9));
  if (motion_steps > 0) {
    const double motion_time = motion_steps * cfg.step_s;
    w.feedforward_vx = (x1 - x0) / motion_time;
    w.feedforward_vy = (y1 - y0) / motion_time;
    w.feedforward_wz = action.dyaw / motion_time;
    for (int k = 1; k <= motion_steps; ++k) {
      const double f = static_cast<double>(k) / motion_steps;
      w.gripper_x = x0 + f * (x1 - x0);
      w.gripper_y = y0 + f * (y1 - y0);
      w.gripper_yaw = yaw0 + f * action.dyaw;
      w.raw_step();
    }
  }
  w.feedforward_vx = w.feedforward_vy = w.feedforward_wz = 0.0;
  w.gripper_x = x1;
  w.gripper_y = y1;
  w.gripper_yaw = wrap_angle(yaw1);
  {
    double x = 0.0;
    double y = 0.0;
    double yaw = 0.0;
    w.palm_pose(x, y, yaw);
    if (std::hypot(x1 - x, y1 - y) > kStallDistance ||
        std::abs(wrap_angle(yaw1 - yaw)) > kStallYaw) {
      // Jammed: the tool stops where the force limit left it instead of straining on.
      result.stalled = true;
      w.gripper_x = x;
      w.gripper_y = y;
      w.gripper_yaw = yaw;
    }
  }

  // 2. Jaw command: the fingers move at jaw_speed with grip_force until they stop (on an object,
  //    or at their end stop). Closing grasps an object only if both fingers touch it at the end.
  const bool close = action.jaw == JawCommand::kClose && !w.jaw_closed;
  const bool open = action.jaw == JawCommand::kOpen && w.jaw_closed;
  if (close || open) {
    if (open) w.release_grasp();
    w.jaw_closed = close;
    w.jaw_gap = close ? g.jaw_closed_gap : g.jaw_open_gap;
    w.finger_mode = close ? Impl::FingerMode::kClose : Impl::FingerMode::kOpen;
    const double travel = (g.jaw_open_gap - g.jaw_closed_gap) / 2.0;
    const double half_speed = g.jaw_speed / 2.0;
    const int max_steps =
        static_cast<int>(std::ceil(travel / half_speed / cfg.step_s)) + 10;  // + 0.1 s at 10 ms
    int slow_steps = 0;
    for (int k = 0; k < max_steps; ++k) {
      w.raw_step();
      slow_steps = w.fingers_slow() && k >= 2 ? slow_steps + 1 : 0;
      if (slow_steps >= 2) break;
    }
    if (close) result.grasped = w.grasp_if_held([this](int i) { return is_dropped(i); });
  }

  // 3. Settle: at least settle_min_s, then until every free object is at rest or settle_max_s;
  //    a drop ends the action at once (the episode is over).
  const int min_steps = static_cast<int>(std::ceil(cfg.settle_min_s / cfg.step_s - 1e-9));
  const int max_steps =
      std::max(min_steps, static_cast<int>(std::ceil(cfg.settle_max_s / cfg.step_s - 1e-9)));
  for (int k = 0; k < max_steps; ++k) {
    w.raw_step();
    if (any_dropped()) break;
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
  for (std::size_t i = 0; i < w.bodies.size(); ++i) snap.objects[i] = Impl::get_body(w.bodies[i]);
  snap.gripper[0] = Impl::get_body(w.palm);
  snap.gripper[1] = Impl::get_body(w.finger_body[0]);
  snap.gripper[2] = Impl::get_body(w.finger_body[1]);
  static_cast<WorldScalarState&>(snap) = w;
  return snap;
}

WorldSnapshot World::snapshot_of_scene(const Task& model, const WorldConfig& config,
                                       const SceneState& scene) {
  if (scene.objects.size() != model.objects.size())
    throw std::invalid_argument("World::snapshot_of_scene: scene has " +
                                std::to_string(scene.objects.size()) + " objects, the model has " +
                                std::to_string(model.objects.size()));
  WorldSnapshot snap;
  snap.objects.resize(model.objects.size());
  for (std::size_t i = 0; i < model.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    dQuaternion q;
    yaw_quaternion(o.yaw, q);
    auto& b = snap.objects[i];
    b.position = {o.x, o.y, model.objects[i].height / 2.0};  // upright, resting on the table
    b.quaternion = {q[0], q[1], q[2], q[3]};
  }
  const GripperConfig& g = config.gripper;
  const double gap = std::clamp(scene.gripper.jaw_gap, g.jaw_closed_gap, g.jaw_open_gap);
  place_tool(g, scene.gripper.x, scene.gripper.y, scene.gripper.yaw, gap, snap.gripper);
  snap.gripper_x = scene.gripper.x;
  snap.gripper_y = scene.gripper.y;
  snap.gripper_yaw = scene.gripper.yaw;
  snap.jaw_closed = scene.gripper.jaw_closed;
  snap.jaw_gap = scene.gripper.jaw_closed ? g.jaw_closed_gap : g.jaw_open_gap;
  snap.grasped =
      scene.gripper.grasped >= 0 && scene.gripper.grasped < static_cast<int>(model.objects.size())
          ? scene.gripper.grasped
          : -1;
  return snap;
}

void World::restore(const WorldSnapshot& snap) {
  ensure_ode_ready_for_this_thread();
  Impl& w = *impl_;
  if (snap.objects.size() != w.bodies.size())
    throw std::invalid_argument("World::restore: snapshot has " +
                                std::to_string(snap.objects.size()) + " objects, world has " +
                                std::to_string(w.bodies.size()));
  w.release_grasp();
  dJointGroupEmpty(w.contacts);
  // Put the space's geoms back into one canonical order: ODE's simple space moves a geom to the
  // front of its list when it becomes dirty, so the order (and with it the order of contact rows
  // in the LCP) would otherwise depend on the world's history.
  for (dGeomID geom : w.canonical_geom_order) {
    dSpaceRemove(w.space, geom);
    dSpaceAdd(w.space, geom);
  }
  for (std::size_t i = 0; i < w.bodies.size(); ++i) w.set_body(w.bodies[i], snap.objects[i]);
  w.set_body(w.palm, snap.gripper[0]);
  w.set_body(w.finger_body[0], snap.gripper[1]);
  w.set_body(w.finger_body[1], snap.gripper[2]);
  static_cast<WorldScalarState&>(w) = snap;
  w.grasped = -1;  // re-established with its grasp joint below
  if (snap.grasped >= 0) w.attach_grasp(snap.grasped);
}

bool World::is_dropped(int index) const {
  const Impl& w = *impl_;
  const dReal* p = dBodyGetPosition(w.bodies[static_cast<std::size_t>(index)]);
  return scene::outside_table(p[0], p[1], config_.table_size_x, config_.table_size_y) ||
         scene::below_rest(p[2], w.rest_height[static_cast<std::size_t>(index)],
                           config_.drop_depth);
}

bool World::any_dropped() const {
  for (int i = 0; i < static_cast<int>(impl_->bodies.size()); ++i)
    if (is_dropped(i)) return true;
  return false;
}

bool World::target_in_region() const {
  const dReal* p = dBodyGetPosition(impl_->bodies[Task::kTargetIndex]);
  return scene::in_region(p[0], p[1], task_.region_x, task_.region_y, task_.region_radius) &&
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
  out.jaw_open_gap = config_.gripper.jaw_open_gap;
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
    o.id = static_cast<std::int32_t>(i);
    o.dropped = is_dropped(static_cast<int>(i));
  }
  w.palm_pose(out.gripper.x, out.gripper.y, out.gripper.yaw);
  out.gripper.jaw_gap = w.actual_jaw_gap();
  out.gripper.jaw_closed = w.jaw_closed;
  out.gripper.grasped = w.grasped;
}

}  // namespace rhp::sim
