#include "rhp/sim/task_generator.h"

#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <memory>
#include <stdexcept>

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
/// solids, all centred at the same height so the gap is horizontal). Negative if they overlap.
double clearance(const ObjectSpec& a, const ObjectSpec& b) {
  fcl::CollisionObjectd oa(footprint_geometry(a), planar_pose(a.x, a.y, a.yaw, 0.0));
  fcl::CollisionObjectd ob(footprint_geometry(b), planar_pose(b.x, b.y, b.yaw, 0.0));
  fcl::DistanceRequestd request;
  request.enable_signed_distance = true;
  fcl::DistanceResultd result;
  fcl::distance(&oa, &ob, request, result);
  return result.min_distance;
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
    : task_(task), world_(world) {}

Task TaskGenerator::generate(std::uint64_t seed, int index) const {
  Rng rng = Rng::derive(seed, static_cast<std::uint64_t>(index));
  Task t;
  t.seed = seed;
  t.index = index;
  t.region_radius = task_.region_radius;
  const double half_x = world_.table_size_x / 2.0 - task_.edge_margin;
  const double half_y = world_.table_size_y / 2.0 - task_.edge_margin;

  auto random_object = [&]() {
    ObjectSpec o;
    const bool cylinder = rng.uniform() < task_.cylinder_probability;
    o.shape = cylinder ? ShapeKind::kCylinder : ShapeKind::kBox;
    if (cylinder) {
      o.size_x = o.size_y = rng.uniform(task_.cylinder_diameter_min, task_.cylinder_diameter_max);
    } else {
      o.size_x = rng.uniform(task_.box_side_min, task_.box_side_max);
      o.size_y = rng.uniform(task_.box_side_min, task_.box_side_max);
    }
    o.height = rng.uniform(task_.height_min, task_.height_max);
    o.mass_kg = rng.uniform(task_.mass_min_kg, task_.mass_max_kg);
    o.friction = rng.uniform(task_.friction_min, task_.friction_max);
    o.yaw = rng.uniform(-M_PI, M_PI);
    return o;
  };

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

}  // namespace rhp::sim
