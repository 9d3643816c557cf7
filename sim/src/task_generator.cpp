#include "rhp/sim/task_generator.h"

#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

namespace rhp::sim {
namespace {

std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t rotl(std::uint64_t x, int k) {
  return (x << k) | (x >> (64 - k));
}

std::shared_ptr<fcl::CollisionGeometryd> footprint_geometry(const ObjectSpec& spec) {
  if (spec.shape == ShapeKind::kBox)
    return std::make_shared<fcl::Boxd>(spec.size_x, spec.size_y, spec.height);
  return std::make_shared<fcl::Cylinderd>(spec.size_x / 2.0, spec.height);
}

fcl::Transform3d planar_pose(double x, double y, double yaw, double z) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.translation() = fcl::Vector3d(x, y, z);
  tf.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return tf;
}

/// Planar clearance between two objects standing on the table (FCL distance between their
/// solids, all centred at the same height so the gap is horizontal). Negative if they overlap:
/// the penetration depth, or -infinity where FCL cannot compute one (its EPA throws on some
/// deep overlaps of boxes: "degenerate (zero-area) triangle"). Overlap itself is decided by
/// FCL's collision test, which does not fail.
double clearance(const ObjectSpec& a, const ObjectSpec& b) {
  fcl::CollisionObjectd oa(footprint_geometry(a), planar_pose(a.x, a.y, a.yaw, 0.0));
  fcl::CollisionObjectd ob(footprint_geometry(b), planar_pose(b.x, b.y, b.yaw, 0.0));
  fcl::DistanceRequestd request;
  request.enable_signed_distance = true;
  fcl::DistanceResultd result;
  try {
    fcl::distance(&oa, &ob, request, result);
  } catch (const std::exception&) {
    fcl::CollisionRequestd collision_request;
    fcl::CollisionResultd collision_result;
    if (fcl::collide(&oa, &ob, collision_request, collision_result) == 0) throw;
    return -std::numeric_limits<double>::infinity();
  }
  return result.min_distance;
}

/// Half extents of an object's footprint's axis-aligned bounding box.
std::array<double, 2> half_extents(const ObjectSpec& o) {
  if (o.shape == ShapeKind::kCylinder) return {o.size_x / 2.0, o.size_x / 2.0};
  const double c = std::abs(std::cos(o.yaw));
  const double s = std::abs(std::sin(o.yaw));
  return {(c * o.size_x + s * o.size_y) / 2.0, (s * o.size_x + c * o.size_y) / 2.0};
}

/// Half-width of an object's footprint along the unit direction (ux, uy) (its support function).
double support(const ObjectSpec& o, double ux, double uy) {
  if (o.shape == ShapeKind::kCylinder) return o.size_x / 2.0;
  const double c = std::cos(o.yaw);
  const double s = std::sin(o.yaw);
  return (std::abs(ux * c + uy * s) * o.size_x + std::abs(-ux * s + uy * c) * o.size_y) / 2.0;
}

double inscribed_half_width(const ObjectSpec& o) {
  return std::min(o.size_x, o.size_y) / 2.0;
}

/// Smallest distance from the footprint's bounding box to a table edge (negative if it sticks out).
double edge_distance(const ObjectSpec& o, const WorldConfig& w) {
  const auto h = half_extents(o);
  return std::min(w.table_size_x / 2.0 - std::abs(o.x) - h[0],
                  w.table_size_y / 2.0 - std::abs(o.y) - h[1]);
}

/// Edge e (0 = +x, 1 = -x, 2 = +y, 3 = -y): outward normal, and the centre's distance to it.
std::array<double, 2> edge_normal(int e) {
  switch (e) {
    case 0:
      return {1.0, 0.0};
    case 1:
      return {-1.0, 0.0};
    case 2:
      return {0.0, 1.0};
    default:
      return {0.0, -1.0};
  }
}

double distance_to_edge(double x, double y, int e, const WorldConfig& w) {
  const auto n = edge_normal(e);
  const double half = n[0] != 0.0 ? w.table_size_x / 2.0 : w.table_size_y / 2.0;
  return half - (x * n[0] + y * n[1]);
}

/// Approach directions sampled by jaw_blocked_fraction, and the length of the swept approach.
constexpr int kJawDirections = 36;
constexpr double kJawSweep = 0.15;

/// Share of approach directions from which the open jaw, moving in a straight line over kJawSweep
/// to be centred on the target, sweeps a finger through a clutter object (the target ignored).
double jaw_blocked_share(const Task& task, const WorldConfig& world) {
  const ObjectSpec& target = task.objects[Task::kTargetIndex];
  const GripperConfig& g = world.gripper;
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> clutter;
  for (std::size_t i = 1; i < task.objects.size(); ++i) {
    const ObjectSpec& o = task.objects[i];
    clutter.push_back(std::make_unique<fcl::CollisionObjectd>(footprint_geometry(o),
                                                              planar_pose(o.x, o.y, o.yaw, 0.0)));
  }
  if (clutter.empty()) return 0.0;
  const auto swept =
      std::make_shared<fcl::Boxd>(kJawSweep + g.finger_length, g.finger_width, g.finger_height);
  const double lateral = g.jaw_open_gap / 2.0 + g.finger_width / 2.0;
  int blocked = 0;
  for (int k = 0; k < kJawDirections; ++k) {
    const double yaw = 2.0 * M_PI * k / kJawDirections;
    const double ux = std::cos(yaw);
    const double uy = std::sin(yaw);
    bool hit = false;
    for (const double side : {1.0, -1.0}) {
      const double cx = target.x + ux * kJawSweep / 2.0 - uy * lateral * side;
      const double cy = target.y + uy * kJawSweep / 2.0 + ux * lateral * side;
      const fcl::CollisionObjectd finger(swept, planar_pose(cx, cy, yaw, 0.0));
      for (const auto& o : clutter) {
        fcl::CollisionRequestd request;
        fcl::CollisionResultd result;
        if (fcl::collide(&finger, o.get(), request, result) > 0) {
          hit = true;
          break;
        }
      }
      if (hit) break;
    }
    if (hit) ++blocked;
  }
  return static_cast<double>(blocked) / kJawDirections;
}

/// Between the target and edge e: nearer the edge than the target, and along the edge within the
/// span of target and region widened by the region radius.
bool towards_edge(const ObjectSpec& o, const Task& t, int e, const WorldConfig& w) {
  const ObjectSpec& target = t.objects[Task::kTargetIndex];
  if (distance_to_edge(o.x, o.y, e, w) >= distance_to_edge(target.x, target.y, e, w)) return false;
  const bool along_y = e < 2;  // edges +-x run along y
  const double lt = along_y ? target.y : target.x;
  const double lr = along_y ? t.region_y : t.region_x;
  const double lo = along_y ? o.y : o.x;
  return lo >= std::min(lt, lr) - t.region_radius && lo <= std::max(lt, lr) + t.region_radius;
}

bool on_the_way(const ObjectSpec& o, const Task& t, const TaskConfig& c) {
  const ObjectSpec& target = t.objects[Task::kTargetIndex];
  const double dx = t.region_x - target.x;
  const double dy = t.region_y - target.y;
  const double len = std::hypot(dx, dy);
  if (len <= 0.0) return false;
  const double along = ((o.x - target.x) * dx + (o.y - target.y) * dy) / (len * len);
  const double lateral = std::abs((o.x - target.x) * dy - (o.y - target.y) * dx) / len;
  return along >= c.blocker_min_fraction && along <= c.blocker_max_fraction &&
         lateral < inscribed_half_width(target) + inscribed_half_width(o);
}

int nearest_edge(double x, double y, const WorldConfig& w) {
  int best = 0;
  for (int e = 1; e < 4; ++e)
    if (distance_to_edge(x, y, e, w) < distance_to_edge(x, y, best, w)) best = e;
  return best;
}

/// A random object of the task distribution, at the origin with a random yaw. The draws' order is
/// part of the task format: the sparse profile's tasks depend on it.
ObjectSpec random_object_spec(const TaskConfig& c, Rng& rng) {
  ObjectSpec o;
  const bool cylinder = rng.uniform() < c.cylinder_probability;
  o.shape = cylinder ? ShapeKind::kCylinder : ShapeKind::kBox;
  if (cylinder) {
    o.size_x = o.size_y = rng.uniform(c.cylinder_diameter_min, c.cylinder_diameter_max);
  } else {
    o.size_x = rng.uniform(c.box_side_min, c.box_side_max);
    o.size_y = rng.uniform(c.box_side_min, c.box_side_max);
  }
  o.height = rng.uniform(c.height_min, c.height_max);
  o.mass_kg = rng.uniform(c.mass_min_kg, c.mass_max_kg);
  o.friction = rng.uniform(c.friction_min, c.friction_max);
  o.yaw = rng.uniform(-M_PI, M_PI);
  return o;
}

}  // namespace

Rng::Rng(std::uint64_t seed) {
  std::uint64_t x = seed;
  for (auto& s : s_) s = splitmix64(x);
}

std::uint64_t Rng::next_u64() {
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double Rng::uniform() {
  return static_cast<double>(next_u64() >> 11) * 0x1.0p-53;
}

int Rng::uniform_int(int lo, int hi) {
  const auto span = static_cast<std::uint64_t>(hi - lo) + 1;
  return lo + static_cast<int>(next_u64() % span);
}

double Rng::normal() {
  const double u1 = 1.0 - uniform();  // (0, 1]
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

Rng Rng::derive(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t x = seed ^ (0xd1b54a32d192ed03ULL * (stream + 1));
  return Rng(splitmix64(x));
}

TaskGenerator::TaskGenerator(const TaskConfig& task, const WorldConfig& world)
    : task_(task), world_(world) {
  check_task_config(task_, world_);
}

Task TaskGenerator::generate(std::uint64_t seed, int index) const {
  return task_.profile == TaskProfile::kSparse ? generate_sparse(seed, index)
                                               : generate_hard(seed, index);
}

Task TaskGenerator::generate_sparse(std::uint64_t seed, int index) const {
  // The first generator, unchanged: the sparse profile reproduces its tasks exactly.
  Rng rng = Rng::derive(seed, static_cast<std::uint64_t>(index));
  Task t;
  t.seed = seed;
  t.index = index;
  t.region_radius = task_.region_radius;
  const double half_x = world_.table_size_x / 2.0 - task_.edge_margin;
  const double half_y = world_.table_size_y / 2.0 - task_.edge_margin;

  auto random_object = [&]() { return random_object_spec(task_, rng); };

  constexpr int kAttempts = 2000;
  // Target.
  ObjectSpec target = random_object();
  target.x = rng.uniform(-half_x, half_x);
  target.y = rng.uniform(-half_y, half_y);
  t.objects.push_back(target);

  // Target region: inside the table, at least min_target_region_distance from the target.
  const double region_half_x = world_.table_size_x / 2.0 - task_.edge_margin;
  const double region_half_y = world_.table_size_y / 2.0 - task_.edge_margin;
  bool region_placed = false;
  for (int attempt = 0; attempt < kAttempts && !region_placed; ++attempt) {
    t.region_x = rng.uniform(-region_half_x, region_half_x);
    t.region_y = rng.uniform(-region_half_y, region_half_y);
    region_placed = std::hypot(t.region_x - target.x, t.region_y - target.y) >=
                    task_.min_target_region_distance;
  }
  if (!region_placed)
    throw std::runtime_error("task generator: no room for a target region " +
                             std::to_string(task_.min_target_region_distance) +
                             " m from the target");

  // Clutter, each placed without overlap (FCL clearance >= min_clearance).
  const int clutter = rng.uniform_int(task_.min_clutter, task_.max_clutter);
  for (int c = 0; c < clutter; ++c) {
    ObjectSpec o = random_object();
    bool placed = false;
    for (int attempt = 0; attempt < kAttempts && !placed; ++attempt) {
      o.x = rng.uniform(-half_x, half_x);
      o.y = rng.uniform(-half_y, half_y);
      placed = true;
      for (const ObjectSpec& other : t.objects) {
        if (clearance(o, other) < task_.min_clearance) {
          placed = false;
          break;
        }
      }
    }
    if (!placed)
      throw std::runtime_error("task generator: could not place clutter object " +
                               std::to_string(c + 1) + " without overlap");
    t.objects.push_back(o);
  }

  // Gripper: over the table, clear of every object by gripper_clearance (open jaw included).
  const double jaw_radius = world_.gripper.jaw_open_gap / 2.0 + world_.gripper.finger_width;
  bool gripper_placed = false;
  for (int attempt = 0; attempt < kAttempts && !gripper_placed; ++attempt) {
    t.gripper_x = rng.uniform(-half_x, half_x);
    t.gripper_y = rng.uniform(-half_y, half_y);
    t.gripper_yaw = rng.uniform(-M_PI, M_PI);
    gripper_placed = true;
    for (const ObjectSpec& o : t.objects) {
      if (std::hypot(o.x - t.gripper_x, o.y - t.gripper_y) <
          o.footprint_radius() + jaw_radius + task_.gripper_clearance) {
        gripper_placed = false;
        break;
      }
    }
  }
  if (!gripper_placed)
    throw std::runtime_error("task generator: no room for the gripper clear of the objects");
  return t;
}

double footprint_min_width(const ObjectSpec& spec) {
  return std::min(spec.size_x, spec.size_y);
}

TaskFeatures analyse_task(const Task& task, const TaskConfig& config, const WorldConfig& world) {
  TaskFeatures f;
  if (task.objects.empty()) return f;
  const ObjectSpec& target = task.objects[Task::kTargetIndex];
  f.clutter = static_cast<int>(task.objects.size()) - 1;
  f.target_region_distance = std::hypot(task.region_x - target.x, task.region_y - target.y);
  f.region_edge = nearest_edge(task.region_x, task.region_y, world);
  f.region_edge_distance = distance_to_edge(task.region_x, task.region_y, f.region_edge, world);
  f.region_near_edge = f.region_edge_distance <= config.region_edge_distance_max;
  f.target_min_width = footprint_min_width(target);
  f.target_push_only = f.target_min_width > world.gripper.jaw_open_gap;
  f.target_graspable = f.target_min_width <= world.gripper.jaw_open_gap - config.grasp_margin;
  f.min_object_clearance = std::numeric_limits<double>::infinity();
  f.min_clutter_edge_distance = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < task.objects.size(); ++i) {
    const ObjectSpec& o = task.objects[i];
    for (std::size_t k = i + 1; k < task.objects.size(); ++k)
      f.min_object_clearance = std::min(f.min_object_clearance, clearance(o, task.objects[k]));
    if (i == Task::kTargetIndex) continue;
    f.min_clutter_edge_distance = std::min(f.min_clutter_edge_distance, edge_distance(o, world));
    if (!f.has_blocker && on_the_way(o, task, config)) {
      f.has_blocker = true;
      f.blocker_index = static_cast<int>(i);
    }
    if (clearance(o, target) <= config.surrounder_gap_max) ++f.surrounders;
    if (towards_edge(o, task, f.region_edge, world)) f.clutter_towards_edge = true;
  }
  f.jaw_blocked_fraction = jaw_blocked_share(task, world);
  return f;
}

void check_task_config(const TaskConfig& t, const WorldConfig& w) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("task config: " + what); };
  auto ordered = [&](const char* lo_key, double lo, const char* hi_key, double hi) {
    if (lo > hi)
      fail(std::string("task.") + hi_key + " (" + std::to_string(hi) + ") must be >= task." +
           lo_key + " (" + std::to_string(lo) + ")");
  };
  ordered("min_clutter", t.min_clutter, "max_clutter", t.max_clutter);
  if (t.min_clutter < 0 || t.max_clutter > 4) fail("task.min_clutter..max_clutter must be in 0..4");
  ordered("box_side_min", t.box_side_min, "box_side_max", t.box_side_max);
  ordered("cylinder_diameter_min", t.cylinder_diameter_min, "cylinder_diameter_max",
          t.cylinder_diameter_max);
  if (t.profile == TaskProfile::kSparse) return;
  ordered("blocker_min_fraction", t.blocker_min_fraction, "blocker_max_fraction",
          t.blocker_max_fraction);
  ordered("way_clutter_min_fraction", t.way_clutter_min_fraction, "way_clutter_max_fraction",
          t.way_clutter_max_fraction);
  ordered("min_surrounders", t.min_surrounders, "max_surrounders", t.max_surrounders);
  ordered("surrounder_gap_min", t.surrounder_gap_min, "surrounder_gap_max", t.surrounder_gap_max);
  ordered("min_clearance", t.min_clearance, "surrounder_gap_min", t.surrounder_gap_min);
  ordered("region_edge_distance_min", t.region_edge_distance_min, "region_edge_distance_max",
          t.region_edge_distance_max);
  const double jaw = w.gripper.jaw_open_gap;
  const double grasp_cap = jaw - t.grasp_margin;
  if (t.push_only_probability < 1.0) {
    if (t.cylinder_probability < 1.0 && t.box_side_min > grasp_cap)
      fail("graspable targets need task.box_side_min (" + std::to_string(t.box_side_min) +
           ") <= world.gripper.jaw_open_gap - task.grasp_margin (" + std::to_string(grasp_cap) +
           ")");
    if (t.cylinder_probability > 0.0 && t.cylinder_diameter_min > grasp_cap)
      fail("graspable targets need task.cylinder_diameter_min (" +
           std::to_string(t.cylinder_diameter_min) +
           ") <= world.gripper.jaw_open_gap - task.grasp_margin (" + std::to_string(grasp_cap) +
           ")");
  }
  if (t.push_only_probability > 0.0 && jaw + t.push_only_margin > t.push_only_max_width)
    fail("push-only targets need world.gripper.jaw_open_gap + task.push_only_margin (" +
         std::to_string(jaw + t.push_only_margin) + ") <= task.push_only_max_width (" +
         std::to_string(t.push_only_max_width) + ")");
  const double half = std::min(w.table_size_x, w.table_size_y) / 2.0;
  if (half - std::max(t.edge_margin, t.region_edge_distance_max) <= 0.0)
    fail("task.region_edge_distance_max (" + std::to_string(t.region_edge_distance_max) +
         ") leaves no room for a region away from the edges");
  if (t.edge_region_probability > 0.0 && t.region_edge_distance_max < t.edge_margin)
    fail("task.region_edge_distance_max (" + std::to_string(t.region_edge_distance_max) +
         ") must be >= task.edge_margin (" + std::to_string(t.edge_margin) +
         ") for regions near an edge");
}

namespace {

/// What a hard task is made of, drawn once per (seed, index) so the shares do not depend on
/// which geometry attempts succeed.
struct HardPlan {
  int clutter = 0;
  bool edge_region = false;
  bool push_only = false;
  int surrounders = 0;
};

/// One attempt at building a hard task from `rng`; false if some placement ran out of attempts.
bool build_hard(Rng& rng, const TaskConfig& c, const WorldConfig& w, const HardPlan& plan,
                Task& t) {
  constexpr int kPlaceAttempts = 100;
  const double half_x = w.table_size_x / 2.0;
  const double half_y = w.table_size_y / 2.0;
  const double jaw = w.gripper.jaw_open_gap;

  auto random_object = [&]() { return random_object_spec(c, rng); };
  auto clear_of_all = [&](const ObjectSpec& o, std::size_t skip = SIZE_MAX) {
    for (std::size_t i = 0; i < t.objects.size(); ++i) {
      if (i == skip) continue;
      if (clearance(o, t.objects[i]) < c.min_clearance) return false;
    }
    return true;
  };
  auto clutter_inside = [&](const ObjectSpec& o) {
    return edge_distance(o, w) >= c.clutter_edge_margin;
  };

  // Target: push-only (narrowest width above the open jaw by push_only_margin) or graspable.
  ObjectSpec target = random_object();
  if (plan.push_only) {
    const double lo = jaw + c.push_only_margin;
    const double hi = std::max(lo, c.push_only_max_width);
    target.size_x = rng.uniform(lo, hi);
    target.size_y = target.shape == ShapeKind::kCylinder ? target.size_x : rng.uniform(lo, hi);
  } else {
    const double cap = jaw - c.grasp_margin;
    if (target.shape == ShapeKind::kCylinder && target.size_x > cap) {
      target.size_x = target.size_y =
          rng.uniform(c.cylinder_diameter_min, std::min(c.cylinder_diameter_max, cap));
    } else if (target.shape == ShapeKind::kBox && footprint_min_width(target) > cap) {
      double& narrow = target.size_x <= target.size_y ? target.size_x : target.size_y;
      narrow = rng.uniform(c.box_side_min, std::min(c.box_side_max, cap));
    }
  }

  // Region: near one edge, or farther than region_edge_distance_max from every edge.
  int edge = -1;
  if (plan.edge_region) {
    edge = rng.uniform_int(0, 3);
    const auto n = edge_normal(edge);
    const double d = rng.uniform(c.region_edge_distance_min, c.region_edge_distance_max);
    if (n[0] != 0.0) {
      t.region_x = n[0] * (half_x - d);
      t.region_y = rng.uniform(-(half_y - c.edge_margin), half_y - c.edge_margin);
    } else {
      t.region_y = n[1] * (half_y - d);
      t.region_x = rng.uniform(-(half_x - c.edge_margin), half_x - c.edge_margin);
    }
    // Near one edge only: the nearest edge must be the chosen one (not a corner's other edge
    // nearer still), so "towards the edge" is about this edge.
    if (nearest_edge(t.region_x, t.region_y, w) != edge) return false;
  } else {
    const double mx = half_x - std::max(c.edge_margin, c.region_edge_distance_max) - 1e-6;
    const double my = half_y - std::max(c.edge_margin, c.region_edge_distance_max) - 1e-6;
    t.region_x = rng.uniform(-mx, mx);
    t.region_y = rng.uniform(-my, my);
  }

  // Target position: centre edge_margin inside, footprint clutter_edge_margin inside, far enough
  // from the region, and in edge tasks farther from that edge than the region by region_radius.
  bool placed = false;
  for (int a = 0; a < kPlaceAttempts && !placed; ++a) {
    target.x = rng.uniform(-(half_x - c.edge_margin), half_x - c.edge_margin);
    target.y = rng.uniform(-(half_y - c.edge_margin), half_y - c.edge_margin);
    placed =
        edge_distance(target, w) >= c.clutter_edge_margin &&
        std::hypot(t.region_x - target.x, t.region_y - target.y) >= c.min_target_region_distance;
    if (placed && edge >= 0) {
      placed = distance_to_edge(target.x, target.y, edge, w) >=
               distance_to_edge(t.region_x, t.region_y, edge, w) + t.region_radius;
      // The way to the region heads for the edge: a straight shove carries on towards it.
      const auto n = edge_normal(edge);
      const double len = std::hypot(t.region_x - target.x, t.region_y - target.y);
      placed = placed && ((t.region_x - target.x) * n[0] + (t.region_y - target.y) * n[1]) >=
                             std::cos(c.edge_heading_max_angle) * len;
    }
  }
  if (!placed) return false;
  t.objects.push_back(target);

  // Places o on the straight way from the target to the region: its centre projects between the
  // fractions lo and hi of the way's length and lies at most blocker_lateral_fraction of both
  // inscribed half-widths off its line, so a straight push of the target hits it whatever the
  // orientations; `also` is a further condition on the placement. False after kPlaceAttempts.
  auto place_on_the_way = [&](ObjectSpec& o, double lo, double hi, auto&& also) {
    const double dx = t.region_x - target.x;
    const double dy = t.region_y - target.y;
    const double len = std::hypot(dx, dy);
    const double px = -dy / len;
    const double py = dx / len;
    const double reach = inscribed_half_width(target) + inscribed_half_width(o);
    for (int a = 0; a < kPlaceAttempts; ++a) {
      const double along = rng.uniform(lo, hi);
      const double lateral = rng.uniform(-1.0, 1.0) * c.blocker_lateral_fraction * reach;
      o.x = target.x + along * dx + lateral * px;
      o.y = target.y + along * dy + lateral * py;
      if (clutter_inside(o) && clear_of_all(o) && also(o)) return true;
    }
    return false;
  };

  int remaining = plan.clutter;
  // 1. The blocker, on the straight way from the target to the region.
  if (remaining > 0) {
    ObjectSpec o = random_object();
    o.mass_kg = rng.uniform(c.obstacle_mass_min_kg, c.obstacle_mass_max_kg);
    if (!place_on_the_way(
            o, c.blocker_min_fraction, c.blocker_max_fraction,
            [&](const ObjectSpec& b) { return edge < 0 || towards_edge(b, t, edge, w); }))
      return false;
    t.objects.push_back(o);
    --remaining;
  }

  // A surrounder: at a random bearing, gap_min..gap_max (FCL) from the target.
  int surrounders_placed = 0;
  auto place_surrounder = [&]() {
    ObjectSpec o = random_object();
    o.mass_kg = rng.uniform(c.obstacle_mass_min_kg, c.obstacle_mass_max_kg);
    for (int a = 0; a < kPlaceAttempts; ++a) {
      const double bearing = rng.uniform(-M_PI, M_PI);
      const double ux = std::cos(bearing);
      const double uy = std::sin(bearing);
      const double gap = rng.uniform(c.surrounder_gap_min, c.surrounder_gap_max);
      const double r = support(target, ux, uy) + gap + support(o, ux, uy);
      o.x = target.x + r * ux;
      o.y = target.y + r * uy;
      if (!clutter_inside(o)) continue;
      const double g = clearance(o, target);
      if (g < c.surrounder_gap_min || g > c.surrounder_gap_max) continue;
      if (!clear_of_all(o, Task::kTargetIndex)) continue;
      t.objects.push_back(o);
      // The surrounders keep the open jaw from most approach directions (graspable targets; a
      // push-only target cannot be grasped from any).
      if (!plan.push_only && jaw_blocked_share(t, w) < c.min_jaw_blocked_fraction) {
        t.objects.pop_back();
        continue;
      }
      ++surrounders_placed;
      return true;
    }
    return false;
  };

  // 2. The first surrounder.
  if (remaining > 0 && plan.surrounders > 0) {
    if (!place_surrounder()) return false;
    --remaining;
  }
  // 3. In edge tasks, an object between the region and its edge, its footprint within 4 cm of
  //    clutter_edge_margin from that edge.
  if (remaining > 0 && edge >= 0) {
    ObjectSpec o = random_object();
    const auto n = edge_normal(edge);
    const bool along_y = edge < 2;
    const double lt = along_y ? target.y : target.x;
    const double lr = along_y ? t.region_y : t.region_x;
    placed = false;
    for (int a = 0; a < kPlaceAttempts && !placed; ++a) {
      const auto h = half_extents(o);
      const double depth = c.clutter_edge_margin + rng.uniform(0.0, 0.04);
      // On (or near) the continuation of the way beyond the region: where a shove ends up.
      const double edge_depth = distance_to_edge(t.region_x, t.region_y, edge, w) - depth - h[0];
      const double dn = distance_to_edge(target.x, target.y, edge, w) -
                        distance_to_edge(t.region_x, t.region_y, edge, w);
      const double l_line = lr + (lr - lt) * (dn > 1e-9 ? edge_depth / dn : 0.0);
      const double l =
          std::clamp(l_line + rng.uniform(-0.5, 0.5) * t.region_radius,
                     std::min(lt, lr) - t.region_radius, std::max(lt, lr) + t.region_radius);
      if (along_y) {
        o.x = n[0] * (half_x - depth - h[0]);
        o.y = l;
      } else {
        o.y = n[1] * (half_y - depth - h[1]);
        o.x = l;
      }
      placed = clutter_inside(o) && clear_of_all(o) && towards_edge(o, t, edge, w);
    }
    if (!placed) return false;
    t.objects.push_back(o);
    --remaining;
  }
  // 4. Further surrounders.
  while (remaining > 0 && surrounders_placed < plan.surrounders) {
    if (!place_surrounder()) return false;
    --remaining;
  }
  // 5. Further clutter on the way (more blockers), else anywhere on the table.
  for (; remaining > 0; --remaining) {
    ObjectSpec o = random_object();
    placed = place_on_the_way(o, c.way_clutter_min_fraction, c.way_clutter_max_fraction,
                              [](const ObjectSpec&) { return true; });
    for (int a = 0; a < kPlaceAttempts && !placed; ++a) {
      o.x = rng.uniform(-half_x, half_x);
      o.y = rng.uniform(-half_y, half_y);
      placed = clutter_inside(o) && clear_of_all(o);
    }
    if (!placed) return false;
    t.objects.push_back(o);
  }

  // Gripper: over the table, clear of every object by gripper_clearance (open jaw included).
  const double jaw_radius = jaw / 2.0 + w.gripper.finger_width;
  for (int a = 0; a < 4 * kPlaceAttempts; ++a) {
    t.gripper_x = rng.uniform(-(half_x - c.edge_margin), half_x - c.edge_margin);
    t.gripper_y = rng.uniform(-(half_y - c.edge_margin), half_y - c.edge_margin);
    t.gripper_yaw = rng.uniform(-M_PI, M_PI);
    if (std::hypot(t.gripper_x - target.x, t.gripper_y - target.y) > c.gripper_start_max_distance)
      continue;
    bool clear = true;
    for (const ObjectSpec& o : t.objects) {
      if (std::hypot(o.x - t.gripper_x, o.y - t.gripper_y) <
          o.footprint_radius() + jaw_radius + c.gripper_clearance) {
        clear = false;
        break;
      }
    }
    if (clear) return true;
  }
  return false;
}

}  // namespace

Task TaskGenerator::generate_hard(std::uint64_t seed, int index) const {
  Rng plan_rng = Rng::derive(seed, static_cast<std::uint64_t>(index));
  HardPlan plan;
  plan.clutter = plan_rng.uniform_int(task_.min_clutter, task_.max_clutter);
  plan.edge_region = plan_rng.uniform() < task_.edge_region_probability;
  plan.push_only = plan_rng.uniform() < task_.push_only_probability;
  plan.surrounders = plan_rng.uniform_int(task_.min_surrounders, task_.max_surrounders);
  const std::uint64_t sub_seed = plan_rng.next_u64();
  constexpr int kTaskAttempts = 200;
  for (int attempt = 0; attempt < kTaskAttempts; ++attempt) {
    Rng rng = Rng::derive(sub_seed, static_cast<std::uint64_t>(attempt));
    Task t;
    t.seed = seed;
    t.index = index;
    t.region_radius = task_.region_radius;
    if (build_hard(rng, task_, world_, plan, t)) return t;
  }
  throw std::runtime_error("task generator: could not build a hard task (seed " +
                           std::to_string(seed) + ", index " + std::to_string(index) + ", " +
                           std::to_string(plan.clutter) + " clutter objects) in " +
                           std::to_string(kTaskAttempts) +
                           " attempts; the task config leaves too little room on the table");
}

}  // namespace rhp::sim
