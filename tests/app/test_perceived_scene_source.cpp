// Camera perception as rhpd's scene source (rhp/app/perceived_scene_source.h): a cell whose
// world a test sets, seen through the virtual camera with the shipped camera file's mount, noise
// and blur, calibrated from the empty table at start. What latest() passes on (poses within the
// camera's accuracy, the tool from the cell), when it holds (an object missing in mid-table) and
// says so, and what it reports as dropped (an object beyond the edge, or lost at an edge).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <thread>

#include "rhp/app/perceived_scene_source.h"
#include "rhp/config/reader.h"

namespace rhp::app {
namespace {

const std::string kShippedCamera = config::default_config_dir() + "/camera.yaml";

/// A cell whose executed world the test sets: truth() is what the camera renders, latest() is
/// the cell's own observer (the tool at a known pose, objects where the test put them).
class TestCell final : public CellSceneSource {
 public:
  sim::Task prepare(int index, const RegionOverride&) override {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = sim::Task{};
    task_.index = index;
    const double sizes[][3] = {{0.05, 0.04, 0.05}, {0.06, 0.03, 0.04}, {0.04, 0.04, 0.06}};
    const double poses[][3] = {{-0.10, 0.05, 0.3}, {0.08, -0.06, -0.7}, {0.12, 0.12, 1.2}};
    for (int i = 0; i < 3; ++i) {
      sim::ObjectSpec o;
      o.shape = i == 2 ? scene::ShapeKind::kCylinder : scene::ShapeKind::kBox;
      o.size_x = sizes[i][0];
      o.size_y = i == 2 ? sizes[i][0] : sizes[i][1];
      o.height = sizes[i][2];
      o.x = poses[i][0];
      o.y = poses[i][1];
      o.yaw = i == 2 ? 0.0 : poses[i][2];
      task_.objects.push_back(o);
    }
    task_.region_x = 0.2;
    task_.region_y = -0.15;
    laid_out_ = false;
    return task_;
  }
  void lay_out() override {
    std::lock_guard<std::mutex> lock(mutex_);
    world_ = scene::SceneState{};
    for (std::size_t i = 0; i < task_.objects.size(); ++i) {
      const sim::ObjectSpec& s = task_.objects[i];
      scene::SceneObject o;
      o.id = static_cast<std::int32_t>(i);
      o.shape = s.shape;
      o.size_x = s.size_x;
      o.size_y = s.size_y;
      o.height = s.height;
      o.x = s.x;
      o.y = s.y;
      o.z = s.height / 2.0;
      o.yaw = s.yaw;
      o.is_target = i == 0;
      world_.objects.push_back(o);
    }
    world_.region_x = task_.region_x;
    world_.region_y = task_.region_y;
    world_.gripper.x = -0.2;
    world_.gripper.y = 0.21;
    laid_out_ = true;
  }
  void clear() override {
    std::lock_guard<std::mutex> lock(mutex_);
    laid_out_ = false;
  }
  bool truth(scene::SceneState& out, bool& at_rest) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!laid_out_) return false;
    out = world_;
    out.objects.clear();
    for (std::size_t i = 0; i < world_.objects.size(); ++i)
      if (!hidden_[i]) out.objects.push_back(world_.objects[i]);  // a hidden one is not drawn
    at_rest = true;
    return true;
  }
  bool latest(scene::SceneState& out) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!laid_out_) return false;
    out = world_;
    return true;
  }
  [[nodiscard]] std::string describe() const override { return "test cell"; }

  /// Moves object `i` (the camera sees it there from its next frame on).
  void move(std::size_t i, double x, double y, double z) {
    std::lock_guard<std::mutex> lock(mutex_);
    world_.objects[i].x = x;
    world_.objects[i].y = y;
    world_.objects[i].z = z;
  }
  /// Takes object `i` out of the camera's view (an occlusion, an unreadable marker).
  void hide(std::size_t i, bool hidden) {
    std::lock_guard<std::mutex> lock(mutex_);
    hidden_[i] = hidden;
  }
  scene::SceneState world() {
    std::lock_guard<std::mutex> lock(mutex_);
    return world_;
  }

 private:
  std::mutex mutex_;
  sim::Task task_;
  scene::SceneState world_;
  bool laid_out_ = false;
  bool hidden_[3] = {false, false, false};
};

struct Recorded {
  std::mutex mutex;
  int frames = 0;
  int perceived = 0;
  std::vector<std::vector<std::string>> holds;
};

PerceivedSourceOptions options_for(Recorded& recorded) {
  PerceivedSourceOptions o;
  o.camera = CameraKind::kVirtual;
  o.camera_config = hal::camera::load_camera_config(kShippedCamera);
  o.perception = hal::perception::load_perception_config(kShippedCamera);
  o.on_frame = [&recorded](const hal::camera::Frame&) {
    std::lock_guard<std::mutex> lock(recorded.mutex);
    ++recorded.frames;
  };
  o.on_perceived = [&recorded](const hal::perception::ObservedScene&, std::int64_t) {
    std::lock_guard<std::mutex> lock(recorded.mutex);
    ++recorded.perceived;
  };
  o.on_hold = [&recorded](const std::vector<std::string>& problems) {
    std::lock_guard<std::mutex> lock(recorded.mutex);
    recorded.holds.push_back(problems);
  };
  return o;
}

/// Polls `condition` until it holds or 20 s pass (a bound for a slow machine, not a timing claim).
bool eventually(const std::function<bool()>& condition) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

struct Fixture {
  Recorded recorded;
  TestCell* cell = nullptr;
  std::unique_ptr<PerceivedCellSource> source;
  Fixture() {
    auto owned = std::make_unique<TestCell>();
    cell = owned.get();
    source = std::make_unique<PerceivedCellSource>(std::move(owned), options_for(recorded));
    (void)source->prepare(0, {});
    source->lay_out();
  }
};

TEST(PerceivedCellSource, NothingBeforeTheLayOutThenTheObjectsAsTheCameraSeesThem) {
  Recorded recorded;
  auto owned = std::make_unique<TestCell>();
  TestCell* cell = owned.get();
  PerceivedCellSource source(std::move(owned), options_for(recorded));
  // Calibrated from the empty table at start: well below a pixel on the shipped camera.
  EXPECT_GT(source.stats().calibration_rms_px, 0.0);
  EXPECT_LT(source.stats().calibration_rms_px, 1.0);
  scene::SceneState seen;
  (void)source.prepare(0, {});
  EXPECT_FALSE(source.latest(seen)) << "nothing is laid out yet";
  source.lay_out();
  ASSERT_TRUE(eventually([&] { return source.latest(seen); })) << source.stats().failure;
  const scene::SceneState truth = cell->world();
  ASSERT_EQ(seen.objects.size(), truth.objects.size());
  for (std::size_t i = 0; i < truth.objects.size(); ++i) {
    const scene::SceneObject& s = seen.objects[i];
    const scene::SceneObject& t = truth.objects[i];
    EXPECT_EQ(s.id, t.id);
    EXPECT_EQ(s.shape, t.shape);
    EXPECT_EQ(s.is_target, t.is_target);
    EXPECT_FALSE(s.dropped);
    EXPECT_LT(std::hypot(s.x - t.x, s.y - t.y), 0.005) << "object " << i;
    if (t.shape == scene::ShapeKind::kBox) {  // a cylinder's yaw is its marker's, not a pose
      EXPECT_LT(std::abs(scene::wrap_angle(s.yaw - t.yaw)), 0.05) << "object " << i;
    }
  }
  // The tool and the region are the cell's, not the camera's.
  EXPECT_DOUBLE_EQ(seen.gripper.x, truth.gripper.x);
  EXPECT_DOUBLE_EQ(seen.gripper.y, truth.gripper.y);
  EXPECT_DOUBLE_EQ(seen.region_x, truth.region_x);
  std::lock_guard<std::mutex> lock(recorded.mutex);
  EXPECT_GT(recorded.frames, 10) << "calibration frames and task frames go to on_frame";
  EXPECT_GT(recorded.perceived, 0);
}

TEST(PerceivedCellSource, FollowsAMovedObject) {
  Fixture f;
  scene::SceneState seen;
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen); }));
  f.cell->move(1, 0.0, -0.1, 0.02);
  ASSERT_TRUE(eventually([&] {
    return f.source->latest(seen) && std::hypot(seen.objects[1].x, seen.objects[1].y + 0.1) < 0.005;
  })) << "the moved object's pose must reach latest()";
}

TEST(PerceivedCellSource, HoldsWhileAnObjectIsMissingInMidTableAndSaysWhy) {
  Fixture f;
  scene::SceneState seen;
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen); }));
  f.cell->hide(1, true);
  ASSERT_TRUE(eventually([&] { return !f.source->latest(seen); })) << "must hold";
  const PerceptionStats held = f.source->stats();
  EXPECT_TRUE(held.holding);
  ASSERT_FALSE(held.problems.empty());
  EXPECT_NE(held.problems.front().find("lost"), std::string::npos) << held.problems.front();
  f.cell->hide(1, false);
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen); })) << "the hold must end";
  std::lock_guard<std::mutex> lock(f.recorded.mutex);
  // One report when the hold began (naming object 1), one (empty) when it ended.
  ASSERT_GE(f.recorded.holds.size(), 2u);
  bool named = false;
  for (const auto& hold : f.recorded.holds)
    for (const std::string& p : hold) named = named || p.find("object 1") != std::string::npos;
  EXPECT_TRUE(named);
  EXPECT_TRUE(f.recorded.holds.back().empty());
}

TEST(PerceivedCellSource, AnObjectBeyondTheEdgeIsPassedOnAsDropped) {
  Fixture f;
  scene::SceneState seen;
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen); }));
  f.cell->move(2, 0.35, 0.12, -0.2);  // fell off the +x edge onto the floor
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen) && seen.objects[2].dropped; }))
      << "a fallen object is an observation, not a reason to hold";
  EXPECT_FALSE(seen.objects[0].dropped);
  EXPECT_FALSE(seen.objects[1].dropped);
}

TEST(PerceivedCellSource, AnObjectLostFromViewNearAnEdgeHasFallen) {
  Fixture f;
  scene::SceneState seen;
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen); }));
  // Near the -y edge (3 cm from it), then gone from view.
  f.cell->move(0, -0.10, -0.27, 0.025);
  ASSERT_TRUE(eventually(
      [&] { return f.source->latest(seen) && std::abs(seen.objects[0].y + 0.27) < 0.005; }));
  f.cell->hide(0, true);
  ASSERT_TRUE(eventually([&] { return f.source->latest(seen) && seen.objects[0].dropped; }));
  EXPECT_NEAR(seen.objects[0].y, -0.27, 0.005) << "its last pose on the table";
}

TEST(PerceivedCellSource, ABadCalibrationFileIsRefusedByName) {
  Recorded recorded;
  PerceivedSourceOptions o = options_for(recorded);
  o.calibration_file = "/nonexistent/calibration.yaml";
  try {
    PerceivedCellSource source(std::make_unique<TestCell>(), o);
    FAIL() << "a missing calibration file must be refused";
  } catch (const CellSceneSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/calibration.yaml"), std::string::npos)
        << e.what();
  }
}

TEST(PerceivedCellSource, ACameraSocketNobodyServesIsRefusedByName) {
  Recorded recorded;
  PerceivedSourceOptions o = options_for(recorded);
  o.camera = CameraKind::kSocket;
  o.camera_socket = "/nonexistent/camera.sock";
  try {
    PerceivedCellSource source(std::make_unique<TestCell>(), o);
    FAIL() << "a camera socket nobody serves must be refused";
  } catch (const CellSceneSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/camera.sock"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace rhp::app
