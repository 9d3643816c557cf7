#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "rhp/sim/task_generator.h"
#include "rhp/sim/types.h"

namespace rhp::sim {
namespace {

TEST(TaskGenerator, SameSeedAndIndexGiveTheSameTask) {
  const SimConfig config;
  const TaskGenerator a(config.task, config.world);
  const TaskGenerator b(config.task, config.world);
  EXPECT_EQ(a.generate(7, 3), b.generate(7, 3));
  EXPECT_FALSE(a.generate(7, 3) == a.generate(7, 4));
  EXPECT_FALSE(a.generate(7, 3) == a.generate(8, 3));
}

TEST(TaskGenerator, SparseTasksRespectTheDistribution) {
  SimConfig config;
  config.task = task_profile_defaults(TaskProfile::kSparse);
  const TaskGenerator generator(config.task, config.world);
  int clutter_counts[5] = {0, 0, 0, 0, 0};
  int cylinders = 0;
  int objects = 0;
  for (int i = 0; i < 200; ++i) {
    const Task t = generator.generate(11, i);
    ASSERT_GE(t.objects.size(), 1u);
    ASSERT_LE(t.objects.size(), 5u);
    ++clutter_counts[t.objects.size() - 1];
    const double half = config.world.table_size_x / 2.0 - config.task.edge_margin;
    for (std::size_t k = 0; k < t.objects.size(); ++k) {
      const ObjectSpec& o = t.objects[k];
      ++objects;
      if (o.shape == ShapeKind::kCylinder) {
        ++cylinders;
        EXPECT_EQ(o.size_x, o.size_y);
      }
      EXPECT_LE(std::abs(o.x), half);
      EXPECT_LE(std::abs(o.y), half);
      EXPECT_GE(o.mass_kg, config.task.mass_min_kg);
      EXPECT_LE(o.mass_kg, config.task.mass_max_kg);
      // Pairwise: no two footprints' centres closer than their inscribed radii (no overlap).
      for (std::size_t m = k + 1; m < t.objects.size(); ++m) {
        const ObjectSpec& p = t.objects[m];
        const double inscribed_o = std::min(o.size_x, o.size_y) / 2.0;
        const double inscribed_p = std::min(p.size_x, p.size_y) / 2.0;
        EXPECT_GT(std::hypot(o.x - p.x, o.y - p.y), inscribed_o + inscribed_p) << "task " << i;
      }
    }
    EXPECT_GE(std::hypot(t.objects[0].x - t.region_x, t.objects[0].y - t.region_y),
              config.task.min_target_region_distance);
  }
  for (int n = 0; n < 5; ++n) EXPECT_GT(clutter_counts[n], 10) << n << " clutter objects";
  EXPECT_GT(cylinders, objects / 5);
  EXPECT_LT(cylinders, objects * 3 / 5);
}

TEST(TaskJson, RoundTripIsExact) {
  const SimConfig config;
  const TaskGenerator generator(config.task, config.world);
  for (int i = 0; i < 20; ++i) {
    const Task t = generator.generate(99, i);
    const Task back = task_from_json_text(task_to_json_text(t));
    EXPECT_EQ(back, t) << task_to_json_text(t);
  }
}

TEST(TaskJson, MalformedInputNamesTheProblem) {
  auto message = [](const std::string& text) {
    try {
      (void)task_from_json_text(text);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message("{not json").find("task JSON"), std::string::npos);
  const Task t = TaskGenerator(TaskConfig{}, WorldConfig{}).generate(1, 0);
  nlohmann::json j = t;
  j.erase("region");
  EXPECT_NE(message(j.dump()).find("'region'"), std::string::npos);
  j = t;
  j["objects"][0]["shape"] = "sphere";
  EXPECT_NE(message(j.dump()).find("sphere"), std::string::npos);
  j = t;
  j["objects"][0]["mass_kg"] = -1.0;
  EXPECT_NE(message(j.dump()).find("mass_kg"), std::string::npos);
  j = t;
  j["objects"] = nlohmann::json::array();
  EXPECT_NE(message(j.dump()).find("non-empty"), std::string::npos);
}

TEST(Rng, DerivedStreamsAreReproducibleAndDistinct) {
  Rng a = Rng::derive(5, 1);
  Rng b = Rng::derive(5, 1);
  Rng c = Rng::derive(5, 2);
  for (int i = 0; i < 100; ++i) {
    const auto va = a.next_u64();
    EXPECT_EQ(va, b.next_u64());
    EXPECT_NE(va, c.next_u64());
  }
  Rng u(3);
  double sum = 0.0;
  double sum_sq = 0.0;
  constexpr int kN = 20000;
  for (int i = 0; i < kN; ++i) {
    const double x = u.normal();
    sum += x;
    sum_sq += x * x;
  }
  EXPECT_NEAR(sum / kN, 0.0, 0.05);
  EXPECT_NEAR(sum_sq / kN, 1.0, 0.05);
}

}  // namespace
}  // namespace rhp::sim
