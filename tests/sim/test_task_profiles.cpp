// Task profiles: the hard distribution's guarantees, checked with geometry written here
// independently of the generator (exact planar distances between boxes and discs), the sparse
// profile against tasks captured from the first generator, and the YAML keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "rhp/config/reader.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/types.h"

namespace rhp::sim {
namespace {

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

// ---- independent planar geometry -------------------------------------------------------------

struct P {
  double x, y;
};

std::array<P, 4> corners(const ObjectSpec& o) {
  const double c = std::cos(o.yaw);
  const double s = std::sin(o.yaw);
  const double hx = o.size_x / 2.0;
  const double hy = o.size_y / 2.0;
  std::array<P, 4> out{};
  const double sx[4] = {1, -1, -1, 1};
  const double sy[4] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i)
    out[i] = {o.x + c * sx[i] * hx - s * sy[i] * hy, o.y + s * sx[i] * hx + c * sy[i] * hy};
  return out;
}

double point_segment(P p, P a, P b) {
  const double dx = b.x - a.x;
  const double dy = b.y - a.y;
  const double t =
      std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
  return std::hypot(p.x - a.x - t * dx, p.y - a.y - t * dy);
}

/// Signed distance from a point to a box footprint (negative inside).
double point_box(P p, const ObjectSpec& o) {
  const double c = std::cos(o.yaw);
  const double s = std::sin(o.yaw);
  const double lx = c * (p.x - o.x) + s * (p.y - o.y);
  const double ly = -s * (p.x - o.x) + c * (p.y - o.y);
  const double qx = std::abs(lx) - o.size_x / 2.0;
  const double qy = std::abs(ly) - o.size_y / 2.0;
  if (qx <= 0.0 && qy <= 0.0) return std::max(qx, qy);
  return std::hypot(std::max(qx, 0.0), std::max(qy, 0.0));
}

/// Does an axis separate two boxes (projection intervals disjoint)?
bool separated_on_axis(const std::array<P, 4>& a, const std::array<P, 4>& b, double ax, double ay) {
  double amin = 1e9, amax = -1e9, bmin = 1e9, bmax = -1e9;
  for (const P& p : a) {
    amin = std::min(amin, p.x * ax + p.y * ay);
    amax = std::max(amax, p.x * ax + p.y * ay);
  }
  for (const P& p : b) {
    bmin = std::min(bmin, p.x * ax + p.y * ay);
    bmax = std::max(bmax, p.x * ax + p.y * ay);
  }
  return amax < bmin || bmax < amin;
}

/// Exact planar distance between two footprints; -1 if they overlap.
double footprint_distance(const ObjectSpec& a, const ObjectSpec& b) {
  const bool ca = a.shape == ShapeKind::kCylinder;
  const bool cb = b.shape == ShapeKind::kCylinder;
  if (ca && cb) {
    const double d = std::hypot(a.x - b.x, a.y - b.y) - a.size_x / 2.0 - b.size_x / 2.0;
    return d < 0.0 ? -1.0 : d;
  }
  if (ca || cb) {
    const ObjectSpec& disc = ca ? a : b;
    const ObjectSpec& box = ca ? b : a;
    const double d = point_box({disc.x, disc.y}, box) - disc.size_x / 2.0;
    return d < 0.0 ? -1.0 : d;
  }
  const auto pa = corners(a);
  const auto pb = corners(b);
  bool separated = false;
  for (const ObjectSpec* o : {&a, &b}) {
    separated = separated || separated_on_axis(pa, pb, std::cos(o->yaw), std::sin(o->yaw)) ||
                separated_on_axis(pa, pb, -std::sin(o->yaw), std::cos(o->yaw));
  }
  if (!separated) return -1.0;
  double d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) {
      d = std::min(d, point_segment(pa[i], pb[k], pb[(k + 1) % 4]));
      d = std::min(d, point_segment(pb[i], pa[k], pa[(k + 1) % 4]));
    }
  return d;
}

/// Footprint's distance to the nearest table edge (negative if it sticks out).
double edge_clearance(const ObjectSpec& o, const WorldConfig& w) {
  double d = std::numeric_limits<double>::infinity();
  auto check = [&](double x, double y, double r) {
    d = std::min({d, w.table_size_x / 2.0 - x - r, w.table_size_x / 2.0 + x - r,
                  w.table_size_y / 2.0 - y - r, w.table_size_y / 2.0 + y - r});
  };
  if (o.shape == ShapeKind::kCylinder) {
    check(o.x, o.y, o.size_x / 2.0);
  } else {
    for (const P& p : corners(o)) check(p.x, p.y, 0.0);
  }
  return d;
}

double min_width(const ObjectSpec& o) {
  return std::min(o.size_x, o.size_y);
}

/// Blocker test: centre projects within [lo, hi] of the target-to-region segment, and lies closer
/// to the segment's line than the two inscribed half-widths together.
bool blocks_the_way(const ObjectSpec& o, const Task& t, double lo, double hi) {
  const ObjectSpec& target = t.objects[0];
  const double dx = t.region_x - target.x;
  const double dy = t.region_y - target.y;
  const double l2 = dx * dx + dy * dy;
  const double along = ((o.x - target.x) * dx + (o.y - target.y) * dy) / l2;
  const double lateral = std::abs((o.x - target.x) * dy - (o.y - target.y) * dx) / std::sqrt(l2);
  return along >= lo && along <= hi && lateral < min_width(target) / 2.0 + min_width(o) / 2.0;
}

struct RegionEdge {
  int edge = -1;  ///< 0 +x, 1 -x, 2 +y, 3 -y
  double distance = 0.0;
};

RegionEdge region_edge(const Task& t, const WorldConfig& w) {
  const double d[4] = {w.table_size_x / 2.0 - t.region_x, w.table_size_x / 2.0 + t.region_x,
                       w.table_size_y / 2.0 - t.region_y, w.table_size_y / 2.0 + t.region_y};
  RegionEdge r;
  r.edge = static_cast<int>(std::min_element(d, d + 4) - d);
  r.distance = d[r.edge];
  return r;
}

/// Some clutter object nearer the region's edge than the target, within the lateral span of
/// target and region (widened by the region radius).
bool clutter_between_target_and_edge(const Task& t, const WorldConfig& w, int edge) {
  const ObjectSpec& target = t.objects[0];
  auto depth = [&](double x, double y) {  // coordinate towards the edge
    return edge == 0 ? x : edge == 1 ? -x : edge == 2 ? y : -y;
  };
  auto lateral = [&](double x, double y) { return edge < 2 ? y : x; };
  const double lo = std::min(lateral(target.x, target.y), lateral(t.region_x, t.region_y));
  const double hi = std::max(lateral(target.x, target.y), lateral(t.region_x, t.region_y));
  for (std::size_t i = 1; i < t.objects.size(); ++i) {
    const ObjectSpec& o = t.objects[i];
    if (depth(o.x, o.y) > depth(target.x, target.y) && lateral(o.x, o.y) >= lo - t.region_radius &&
        lateral(o.x, o.y) <= hi + t.region_radius)
      return true;
  }
  (void)w;
  return false;
}

/// Share of 36 approach directions from which the open jaw, moving 0.15 m straight in to be
/// centred on the target, sweeps a finger through a clutter footprint.
double jaw_blocked(const Task& t, const GripperConfig& g) {
  const ObjectSpec& target = t.objects[0];
  constexpr double kSweep = 0.15;
  int blocked = 0;
  for (int k = 0; k < 36; ++k) {
    const double yaw = 2.0 * M_PI * k / 36.0;
    bool hit = false;
    for (const double side : {1.0, -1.0}) {
      ObjectSpec finger;
      finger.shape = ShapeKind::kBox;
      finger.size_x = kSweep + g.finger_length;
      finger.size_y = g.finger_width;
      finger.yaw = yaw;
      const double lat = side * (g.jaw_open_gap / 2.0 + g.finger_width / 2.0);
      finger.x = target.x + std::cos(yaw) * kSweep / 2.0 - std::sin(yaw) * lat;
      finger.y = target.y + std::sin(yaw) * kSweep / 2.0 + std::cos(yaw) * lat;
      for (std::size_t i = 1; i < t.objects.size() && !hit; ++i)
        hit = footprint_distance(finger, t.objects[i]) < 0.0;
    }
    if (hit) ++blocked;
  }
  return blocked / 36.0;
}

// ---- shared checks ---------------------------------------------------------------------------

/// Every task: inside the table, no overlaps (min_clearance), target far enough from the region,
/// the initial open jaw clear of every footprint.
void expect_valid(const Task& t, const TaskConfig& c, const WorldConfig& w) {
  const std::string id = "task " + std::to_string(t.seed) + "/" + std::to_string(t.index);
  ASSERT_GE(t.objects.size(), 1u) << id;
  const ObjectSpec& target = t.objects[0];
  EXPECT_GE(std::hypot(target.x - t.region_x, target.y - t.region_y), c.min_target_region_distance)
      << id;
  EXPECT_LE(std::abs(target.x), w.table_size_x / 2.0 - c.edge_margin) << id;
  EXPECT_LE(std::abs(target.y), w.table_size_y / 2.0 - c.edge_margin) << id;
  for (std::size_t i = 0; i < t.objects.size(); ++i) {
    const ObjectSpec& o = t.objects[i];
    EXPECT_GE(edge_clearance(o, w), c.clutter_edge_margin - 1e-9) << id << " object " << i;
    // Clutter masses come from the general range, the heavy blocker's and surrounders' from the
    // obstacle range (checked per role in HardTasksKeepEveryGuarantee).
    EXPECT_GE(o.mass_kg, std::min(c.mass_min_kg, c.obstacle_mass_min_kg));
    EXPECT_LE(o.mass_kg, std::max(c.mass_max_kg, c.obstacle_mass_max_kg));
    EXPECT_GE(o.friction, c.friction_min);
    EXPECT_LE(o.friction, c.friction_max);
    if (o.shape == ShapeKind::kCylinder) {
      EXPECT_EQ(o.size_x, o.size_y);
    }
    for (std::size_t k = i + 1; k < t.objects.size(); ++k)
      EXPECT_GE(footprint_distance(o, t.objects[k]), c.min_clearance - 1e-6)
          << id << " objects " << i << ", " << k;
    const double jaw_radius = w.gripper.jaw_open_gap / 2.0 + w.gripper.finger_width;
    const double to_gripper =
        o.shape == ShapeKind::kCylinder
            ? std::hypot(o.x - t.gripper_x, o.y - t.gripper_y) - o.size_x / 2.0
            : point_box({t.gripper_x, t.gripper_y}, o);
    EXPECT_GE(to_gripper, jaw_radius + c.gripper_clearance - 1e-9) << id;
    EXPECT_LE(std::abs(t.gripper_x), w.table_size_x / 2.0 - c.edge_margin) << id;
    EXPECT_LE(std::abs(t.gripper_y), w.table_size_y / 2.0 - c.edge_margin) << id;
  }
}

/// Number of clutter objects within the surrounder gap of the target (independent distance).
int surrounders(const Task& t, const TaskConfig& c) {
  int n = 0;
  for (std::size_t i = 1; i < t.objects.size(); ++i) {
    const double d = footprint_distance(t.objects[i], t.objects[0]);
    if (d >= c.surrounder_gap_min - 1e-6 && d <= c.surrounder_gap_max + 1e-6) ++n;
  }
  return n;
}

bool has_blocker(const Task& t, const TaskConfig& c) {
  for (std::size_t i = 1; i < t.objects.size(); ++i)
    if (blocks_the_way(t.objects[i], t, c.blocker_min_fraction, c.blocker_max_fraction))
      return true;
  return false;
}

// ---- tests -----------------------------------------------------------------------------------

TEST(TaskProfile, NamesAndDefaults) {
  EXPECT_STREQ(to_string(TaskProfile::kHard), "hard");
  EXPECT_STREQ(to_string(TaskProfile::kSparse), "sparse");
  EXPECT_EQ(parse_task_profile("hard"), TaskProfile::kHard);
  EXPECT_EQ(parse_task_profile("sparse"), TaskProfile::kSparse);
  try {
    (void)parse_task_profile("medium");
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("medium"), std::string::npos) << what;
    EXPECT_NE(what.find("hard, sparse"), std::string::npos) << what;
  }
  const TaskConfig d;
  const TaskConfig hard = task_profile_defaults(TaskProfile::kHard);
  EXPECT_EQ(d.profile, TaskProfile::kHard);
  EXPECT_EQ(hard.profile, TaskProfile::kHard);
  EXPECT_EQ(hard.min_clutter, 2);
  EXPECT_EQ(hard.max_clutter, 4);
  EXPECT_EQ(d.min_clutter, hard.min_clutter);
  EXPECT_DOUBLE_EQ(d.min_clearance, hard.min_clearance);
  EXPECT_DOUBLE_EQ(d.min_target_region_distance, hard.min_target_region_distance);
  EXPECT_DOUBLE_EQ(hard.edge_region_probability, 0.5);
  EXPECT_DOUBLE_EQ(hard.push_only_probability, 0.33);
  const TaskConfig sparse = task_profile_defaults(TaskProfile::kSparse);
  EXPECT_EQ(sparse.profile, TaskProfile::kSparse);
  EXPECT_EQ(sparse.min_clutter, 0);
  EXPECT_EQ(sparse.max_clutter, 4);
  EXPECT_DOUBLE_EQ(sparse.min_clearance, 0.015);
  EXPECT_DOUBLE_EQ(sparse.min_target_region_distance, 0.15);
  EXPECT_DOUBLE_EQ(sparse.edge_margin, 0.07);
}

/// The sparse profile is the first generator: these tasks were written by it (before the
/// profiles existed) with the 0.11 m open jaw of that time.
TEST(TaskProfile, SparseReproducesTheFirstGeneratorsTasks) {
  WorldConfig world;
  world.table_size_x = world.table_size_y = 0.6;
  world.gripper.jaw_open_gap = 0.11;
  world.gripper.finger_width = 0.012;
  const TaskGenerator generator(task_profile_defaults(TaskProfile::kSparse), world);
  std::ifstream in(data("legacy_sparse_tasks.jsonl"));
  ASSERT_TRUE(in) << data("legacy_sparse_tasks.jsonl");
  std::string line;
  int compared = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const Task legacy = task_from_json_text(line);
    EXPECT_EQ(generator.generate(legacy.seed, legacy.index), legacy) << line;
    ++compared;
  }
  EXPECT_GE(compared, 7);
}

TEST(TaskProfile, HardTasksKeepEveryGuarantee) {
  const SimConfig config;
  const TaskConfig& c = config.task;
  const WorldConfig& w = config.world;
  const TaskGenerator generator(c, w);
  const double jaw = w.gripper.jaw_open_gap;
  int total = 0, edge = 0, push_only = 0, counts[6] = {}, close_to_edge = 0, two_surrounders = 0;
  int graspable = 0, jaw_mostly_blocked = 0;
  int inner_five = 0, inner_five_two_on_way = 0;  // 5 objects, region away from the edges
  for (const std::uint64_t seed : {1ull, 2ull, 3ull, 7ull, 2026ull}) {
    for (int i = 0; i < 80; ++i) {
      const Task t = generator.generate(seed, i);
      const std::string id = task_to_json_text(t);
      ++total;
      expect_valid(t, c, w);
      const int n = static_cast<int>(t.objects.size());
      ASSERT_GE(n, 3) << id;
      ASSERT_LE(n, 5) << id;
      ++counts[n];
      const ObjectSpec& target = t.objects[0];
      // Blocker on the way; at least one surrounder; with 3+ clutter objects mostly two.
      EXPECT_TRUE(has_blocker(t, c)) << id;
      const int s = surrounders(t, c);
      EXPECT_GE(s, 1) << id;
      if (s >= 2) ++two_surrounders;
      // The open jaw cannot come in around a graspable target from most directions.
      if (min_width(target) <= jaw - c.grasp_margin) {
        ++graspable;
        EXPECT_GE(jaw_blocked(t, w.gripper), c.min_jaw_blocked_fraction - 1.5 / 36.0) << id;
        if (jaw_blocked(t, w.gripper) >= c.min_jaw_blocked_fraction) ++jaw_mostly_blocked;
      }
      // Region near an edge, with clutter between the target and that edge; else well inside.
      const RegionEdge re = region_edge(t, w);
      if (re.distance <= c.region_edge_distance_max) {
        ++edge;
        EXPECT_GE(re.distance, c.region_edge_distance_min - 1e-9) << id;
        EXPECT_TRUE(clutter_between_target_and_edge(t, w, re.edge)) << id;
        // The way to the region heads for that edge (within edge_heading_max_angle of its
        // outward normal), so a straight shove carries on towards it.
        const double nx = re.edge == 0 ? 1.0 : re.edge == 1 ? -1.0 : 0.0;
        const double ny = re.edge == 2 ? 1.0 : re.edge == 3 ? -1.0 : 0.0;
        const double wx = t.region_x - target.x;
        const double wy = t.region_y - target.y;
        EXPECT_GE(wx * nx + wy * ny, std::cos(c.edge_heading_max_angle) * std::hypot(wx, wy) - 1e-9)
            << id;
      }
      // The gripper starts near the target.
      EXPECT_LE(std::hypot(t.gripper_x - target.x, t.gripper_y - target.y),
                c.gripper_start_max_distance + 1e-9)
          << id;
      // Clutter beyond the blocker, the surrounders and the edge object goes on the way too:
      // 5-object tasks with the region inside have a second object across the way.
      if (n == 5 && re.distance > c.region_edge_distance_max) {
        ++inner_five;
        int on_way = 0;
        for (int k = 1; k < n; ++k)
          if (blocks_the_way(t.objects[k], t, c.way_clutter_min_fraction,
                             c.way_clutter_max_fraction))
            ++on_way;
        if (on_way >= 2) ++inner_five_two_on_way;
      }
      // Push-only targets wider than the jaw (capped), the rest graspable.
      const double wmin = min_width(target);
      if (wmin > jaw) {
        ++push_only;
        EXPECT_GE(wmin, jaw + c.push_only_margin - 1e-9) << id;
        EXPECT_LE(std::max(target.size_x, target.size_y), c.push_only_max_width + 1e-9) << id;
      } else {
        EXPECT_LE(wmin, jaw - c.grasp_margin + 1e-9) << id;
      }
      double nearest = 1.0;
      for (int k = 1; k < n; ++k) nearest = std::min(nearest, edge_clearance(t.objects[k], w));
      if (nearest < 0.045) ++close_to_edge;
      // The library's analysis agrees with the checks written here.
      const TaskFeatures f = analyse_task(t, c, w);
      EXPECT_EQ(f.clutter, n - 1);
      EXPECT_TRUE(f.has_blocker) << id;
      // The generator places the blocker first: it is object 1, and heavy.
      EXPECT_GE(t.objects[1].mass_kg, c.obstacle_mass_min_kg) << id;
      EXPECT_LE(t.objects[1].mass_kg, c.obstacle_mass_max_kg) << id;
      EXPECT_EQ(f.region_near_edge, re.distance <= c.region_edge_distance_max) << id;
      EXPECT_EQ(f.target_push_only, wmin > jaw) << id;
      EXPECT_EQ(f.target_graspable, wmin <= jaw - c.grasp_margin) << id;
      EXPECT_NEAR(f.jaw_blocked_fraction, jaw_blocked(t, w.gripper), 1.5 / 36.0) << id;
      EXPECT_GE(f.min_object_clearance, c.min_clearance - 1e-9) << id;
    }
  }
  const double edge_share = static_cast<double>(edge) / total;
  const double push_share = static_cast<double>(push_only) / total;
  std::printf(
      "hard tasks %d: objects 3/4/5 = %d/%d/%d, region near edge %.3f, push-only %.3f, "
      "clutter within 4.5 cm of an edge %.3f, 2+ surrounders %.3f, graspable targets "
      "with the open jaw blocked from half the directions %d/%d\n",
      total, counts[3], counts[4], counts[5], edge_share, push_share,
      static_cast<double>(close_to_edge) / total, static_cast<double>(two_surrounders) / total,
      jaw_mostly_blocked, graspable);
  EXPECT_NEAR(edge_share, 0.5, 0.08);
  EXPECT_NEAR(push_share, 0.33, 0.07);
  for (int n = 3; n <= 5; ++n) EXPECT_NEAR(static_cast<double>(counts[n]) / total, 1.0 / 3, 0.08);
  EXPECT_GT(close_to_edge, total / 10);
  EXPECT_GT(two_surrounders, total / 5);
  EXPECT_GE(jaw_mostly_blocked, graspable * 95 / 100);
  std::printf("5-object tasks with the region inside: %d, of them with 2+ objects on the way %d\n",
              inner_five, inner_five_two_on_way);
  EXPECT_GT(inner_five, 20);
  EXPECT_GE(inner_five_two_on_way, inner_five * 9 / 10);
}

TEST(TaskProfile, HardTasksDoNotDependOnTheJawConstant) {
  // The push-only and graspable classes follow the world's open jaw gap, whatever it is.
  for (const double jaw : {0.07, 0.08, 0.11}) {
    SimConfig config;
    config.world.gripper.jaw_open_gap = jaw;
    const TaskGenerator generator(config.task, config.world);
    int push_only = 0;
    for (int i = 0; i < 60; ++i) {
      const Task t = generator.generate(5, i);
      expect_valid(t, config.task, config.world);
      const double wmin = min_width(t.objects[0]);
      if (wmin > jaw) {
        ++push_only;
        EXPECT_GE(wmin, jaw + config.task.push_only_margin - 1e-9);
      } else {
        EXPECT_LE(wmin, jaw - config.task.grasp_margin + 1e-9);
      }
    }
    EXPECT_GT(push_only, 8) << "jaw " << jaw;
    EXPECT_LT(push_only, 35) << "jaw " << jaw;
  }
}

TEST(TaskProfile, ForcedObjectCountsOneToFive) {
  for (int objects = 1; objects <= 5; ++objects) {
    SimConfig config;
    config.task.min_clutter = config.task.max_clutter = objects - 1;
    const TaskGenerator generator(config.task, config.world);
    int edge = 0;
    for (const std::uint64_t seed : {3ull, 11ull}) {
      for (int i = 0; i < 40; ++i) {
        const Task t = generator.generate(seed, i);
        const std::string id = task_to_json_text(t);
        ASSERT_EQ(static_cast<int>(t.objects.size()), objects) << id;
        expect_valid(t, config.task, config.world);
        if (objects >= 2) {
          EXPECT_TRUE(has_blocker(t, config.task)) << id;
        }
        if (objects >= 3) {
          EXPECT_GE(surrounders(t, config.task), 1) << id;
        }
        const RegionEdge re = region_edge(t, config.world);
        if (re.distance <= config.task.region_edge_distance_max) {
          ++edge;
          if (objects >= 2) {
            EXPECT_TRUE(clutter_between_target_and_edge(t, config.world, re.edge)) << id;
          }
        }
      }
    }
    EXPECT_GT(edge, 20) << objects;
    EXPECT_LT(edge, 60) << objects;
  }
}

TEST(TaskProfile, HardTasksAreDeterministic) {
  const SimConfig config;
  const TaskGenerator a(config.task, config.world);
  const TaskGenerator b(config.task, config.world);
  std::vector<Task> forward;
  for (int i = 0; i < 30; ++i) forward.push_back(a.generate(17, i));
  for (int i = 29; i >= 0; --i) EXPECT_EQ(b.generate(17, i), forward[static_cast<std::size_t>(i)]);
  EXPECT_FALSE(a.generate(17, 3) == a.generate(17, 4));
  EXPECT_FALSE(a.generate(17, 3) == a.generate(18, 3));
  for (const Task& t : forward) EXPECT_EQ(task_from_json_text(task_to_json_text(t)), t);
}

TEST(TaskProfile, ImpossibleConfigsThrowWithAClearMessage) {
  auto message = [](const TaskConfig& task, const WorldConfig& world) {
    try {
      (void)TaskGenerator(task, world).generate(1, 0);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SimConfig config;
  TaskConfig t = config.task;
  t.box_side_min = config.world.gripper.jaw_open_gap;  // no graspable box
  t.box_side_max = t.box_side_min + 0.01;
  EXPECT_NE(message(t, config.world).find("box_side_min"), std::string::npos);
  t = config.task;
  t.push_only_max_width = config.world.gripper.jaw_open_gap;
  EXPECT_NE(message(t, config.world).find("push_only_max_width"), std::string::npos);
  t = config.task;
  t.min_target_region_distance = 0.9;
  const std::string crowded = message(t, config.world);
  EXPECT_NE(crowded.find("could not build a hard task"), std::string::npos) << crowded;
  // The sparse profile ignores the hard profile's keys.
  t = task_profile_defaults(TaskProfile::kSparse);
  t.push_only_max_width = 0.02;
  EXPECT_EQ(message(t, config.world), "");
}

std::string load_error(const std::string& path) {
  try {
    (void)load_sim_config_file(path);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(TaskProfile, YamlSelectsTheProfileAndOverrides) {
  const SimConfig shipped = load_sim_config_file(config::default_config_dir() + "/sim.yaml");
  const TaskConfig d;
  const TaskConfig& s = shipped.task;
  EXPECT_EQ(s.profile, d.profile);
  EXPECT_EQ(s.min_clutter, d.min_clutter);
  EXPECT_EQ(s.max_clutter, d.max_clutter);
  EXPECT_DOUBLE_EQ(s.min_clearance, d.min_clearance);
  EXPECT_DOUBLE_EQ(s.min_target_region_distance, d.min_target_region_distance);
  EXPECT_DOUBLE_EQ(s.clutter_edge_margin, d.clutter_edge_margin);
  EXPECT_DOUBLE_EQ(s.blocker_min_fraction, d.blocker_min_fraction);
  EXPECT_DOUBLE_EQ(s.blocker_max_fraction, d.blocker_max_fraction);
  EXPECT_DOUBLE_EQ(s.blocker_lateral_fraction, d.blocker_lateral_fraction);
  EXPECT_EQ(s.min_surrounders, d.min_surrounders);
  EXPECT_EQ(s.max_surrounders, d.max_surrounders);
  EXPECT_DOUBLE_EQ(s.surrounder_gap_min, d.surrounder_gap_min);
  EXPECT_DOUBLE_EQ(s.surrounder_gap_max, d.surrounder_gap_max);
  EXPECT_DOUBLE_EQ(s.min_jaw_blocked_fraction, d.min_jaw_blocked_fraction);
  EXPECT_DOUBLE_EQ(s.edge_region_probability, d.edge_region_probability);
  EXPECT_DOUBLE_EQ(s.region_edge_distance_min, d.region_edge_distance_min);
  EXPECT_DOUBLE_EQ(s.region_edge_distance_max, d.region_edge_distance_max);
  EXPECT_DOUBLE_EQ(s.push_only_probability, d.push_only_probability);
  EXPECT_DOUBLE_EQ(s.push_only_margin, d.push_only_margin);
  EXPECT_DOUBLE_EQ(s.push_only_max_width, d.push_only_max_width);
  EXPECT_DOUBLE_EQ(s.grasp_margin, d.grasp_margin);

  const SimConfig sparse = load_sim_config_file(data("task_sparse.yaml"));
  const TaskConfig sd = task_profile_defaults(TaskProfile::kSparse);
  EXPECT_EQ(sparse.task.profile, TaskProfile::kSparse);
  EXPECT_EQ(sparse.task.min_clutter, sd.min_clutter);
  EXPECT_EQ(sparse.task.max_clutter, 3);  // overridden
  EXPECT_DOUBLE_EQ(sparse.task.min_clearance, sd.min_clearance);
  EXPECT_DOUBLE_EQ(sparse.task.min_target_region_distance, sd.min_target_region_distance);

  const SimConfig hard = load_sim_config_file(data("task_hard_override.yaml"));
  EXPECT_EQ(hard.task.profile, TaskProfile::kHard);
  EXPECT_EQ(hard.task.min_clutter, 4);
  EXPECT_DOUBLE_EQ(hard.task.push_only_probability, 0.5);
  EXPECT_DOUBLE_EQ(hard.task.edge_region_probability, d.edge_region_probability);
}

TEST(TaskProfile, BadYamlIsRefusedNamingTheKey) {
  const std::string profile = load_error(data("bad_task_profile.yaml"));
  EXPECT_NE(profile.find("bad_task_profile.yaml:3"), std::string::npos) << profile;
  EXPECT_NE(profile.find("task.profile"), std::string::npos) << profile;
  EXPECT_NE(profile.find("medium"), std::string::npos) << profile;
  EXPECT_NE(profile.find("hard, sparse"), std::string::npos) << profile;

  const std::string prob = load_error(data("bad_task_edge_probability.yaml"));
  EXPECT_NE(prob.find("task.edge_region_probability"), std::string::npos) << prob;
  EXPECT_NE(prob.find("1.5"), std::string::npos) << prob;
  EXPECT_NE(prob.find("[0, 1]"), std::string::npos) << prob;

  const std::string order = load_error(data("bad_task_gap_order.yaml"));
  EXPECT_NE(order.find("task.surrounder_gap_max"), std::string::npos) << order;
  EXPECT_NE(order.find("surrounder_gap_min"), std::string::npos) << order;

  const std::string gap = load_error(data("bad_task_gap_clearance.yaml"));
  EXPECT_NE(gap.find("task.surrounder_gap_min"), std::string::npos) << gap;
  EXPECT_NE(gap.find("min_clearance"), std::string::npos) << gap;
}

TEST(TaskProfile, GenerationTime) {
  // A measurement, not a limit: median generation time per task for both profiles.
  for (const TaskProfile profile : {TaskProfile::kHard, TaskProfile::kSparse}) {
    SimConfig config;
    config.task = task_profile_defaults(profile);
    const TaskGenerator generator(config.task, config.world);
    std::vector<double> us;
    for (int i = 0; i < 1000; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const Task t = generator.generate(123, i);
      const auto t1 = std::chrono::steady_clock::now();
      ASSERT_FALSE(t.objects.empty());
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    std::nth_element(us.begin(), us.begin() + 500, us.end());
    std::printf("%s: median %.1f us per task (1000 tasks)\n", to_string(profile), us[500]);
  }
}

}  // namespace
}  // namespace rhp::sim

namespace rhp::sim {
namespace {

// Two boxes overlapping deeply, as a hard-task attempt once drew them (seed 1000, task 1128):
// FCL's penetration depth fails on them ("degenerate (zero-area) triangle"). Generation must
// reject the placement and go on, and analysis must call them overlapping, not throw.
TEST(TaskProfile, DeepOverlapsThatFclCannotMeasureCountAsOverlaps) {
  Task t;
  ObjectSpec a;
  a.size_x = 0.050971543534141169896;
  a.size_y = 0.046827657195814824387;
  a.height = 0.041252512176280252409;
  a.x = -0.12671657817001341639;
  a.y = 0.075082552660623400054;
  a.yaw = std::atan2(-0.44667292613311426752, -0.89469732147787361942);
  ObjectSpec b;
  b.size_x = 0.056354664923261368892;
  b.size_y = 0.051472195286072122689;
  b.height = 0.051502161903849971725;
  b.x = -0.11138320053411418509;
  b.y = 0.079539506012641050803;
  b.yaw = std::atan2(-0.91960621229833239276, -0.39284146204584158291);
  t.objects = {a, b};
  t.region_x = 0.1;
  t.region_y = -0.1;
  const SimConfig config;
  TaskFeatures f;
  ASSERT_NO_THROW(f = analyse_task(t, config.task, config.world));
  EXPECT_LT(f.min_object_clearance, 0.0);

  const TaskGenerator generator(config.task, config.world);
  Task generated;
  ASSERT_NO_THROW(generated = generator.generate(1000, 1128));
  const TaskFeatures g = analyse_task(generated, config.task, config.world);
  EXPECT_GE(g.min_object_clearance, config.task.min_clearance - 1e-9);
}

}  // namespace
}  // namespace rhp::sim
