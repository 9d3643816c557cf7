// Marker perception on rendered frames: poses against the renderer's ground truth, the top-face
// height correction, and every reported problem.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "rhp/hal/camera/virtual_camera.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/scene/frames.h"
#include "test_perception_support.h"

namespace rhp {
namespace {

using hal::camera::Frame;
using hal::camera::VirtualCameraRenderer;
using hal::perception::calibration_from_camera;
using hal::perception::MarkerPerception;
using hal::perception::ObservedScene;
using hal::perception::PerceptionConfig;
using hal::perception::ProblemKind;
using hal::perception::registry_from_scene;
using perception_test::make_object;
using perception_test::shipped_camera;
using perception_test::three_object_scene;

constexpr std::int64_t kFramePeriodNs = 33'333'333;

bool has_problem(const ObservedScene& observed, ProblemKind kind, int id) {
  for (const auto& p : observed.problems) {
    if (p.kind == kind && p.marker_id == id) return true;
  }
  return false;
}

class PerceptionTest : public ::testing::Test {
 protected:
  PerceptionTest() : renderer_(shipped_camera()) {}

  MarkerPerception perception_for(const scene::SceneState& layout) const {
    return MarkerPerception(PerceptionConfig{}, renderer_.config().table_markers,
                            calibration_from_camera(renderer_.camera()),
                            registry_from_scene(layout));
  }
  Frame frame_of(const scene::SceneState& s, std::uint64_t sequence) const {
    return Frame{renderer_.render(s, sequence + 1),
                 static_cast<std::int64_t>(sequence) * kFramePeriodNs, sequence, 0};
  }

  VirtualCameraRenderer renderer_;
};

TEST_F(PerceptionTest, PosesMatchGroundTruthWithinMillimetres) {
  const scene::SceneState truth = three_object_scene();
  MarkerPerception perception = perception_for(truth);
  const ObservedScene observed = perception.observe(frame_of(truth, 0));
  ASSERT_TRUE(observed.trustworthy())
      << (observed.problems.empty() ? "" : observed.problems[0].detail);
  ASSERT_EQ(observed.scene.objects.size(), truth.objects.size());
  EXPECT_TRUE(scene::same_objects(observed.scene, truth));  // target first, then by id
  ASSERT_EQ(observed.confidence.size(), truth.objects.size());
  for (std::size_t k = 0; k < truth.objects.size(); ++k) {
    const auto& seen = observed.scene.objects[k];
    const auto& real = truth.objects[k];
    EXPECT_LT(std::hypot(seen.x - real.x, seen.y - real.y), 0.003) << "object " << real.id;
    EXPECT_LT(std::abs(scene::wrap_angle(seen.yaw - real.yaw)), 0.03) << "object " << real.id;
    EXPECT_EQ(seen.shape, real.shape);
    EXPECT_EQ(seen.is_target, real.is_target);
    EXPECT_DOUBLE_EQ(seen.height, real.height);
    EXPECT_GT(observed.confidence[k], 0.8);
  }
  EXPECT_LT(observed.table_reprojection_px, 0.5);
  ASSERT_TRUE(observed.image_to_table.has_value());
}

TEST_F(PerceptionTest, TopFaceHeightCorrectsTheParallaxOfTallObjects) {
  // A tall box far off the optical axis: its top face is seen shifted outwards.
  scene::SceneState truth;
  truth.objects.push_back(
      make_object(3, scene::ShapeKind::kBox, 0.05, 0.05, 0.06, 0.22, 0.2, 0.3, true));
  MarkerPerception with_height = perception_for(truth);
  scene::SceneState flat = truth;
  flat.objects[0].height = 1e-4;  // a registry that claims the marker lies on the table
  MarkerPerception on_table_plane = perception_for(flat);
  const Frame frame = frame_of(truth, 0);
  const auto corrected = with_height.observe(frame);
  const auto uncorrected = on_table_plane.observe(frame);
  ASSERT_EQ(corrected.scene.objects.size(), 1u);
  ASSERT_EQ(uncorrected.scene.objects.size(), 1u);
  const auto error = [&](const scene::SceneObject& o) {
    return std::hypot(o.x - truth.objects[0].x, o.y - truth.objects[0].y);
  };
  EXPECT_LT(error(corrected.scene.objects[0]), 0.003);
  // About height / camera height * distance from the axis: 0.06 / 1.0 * 0.3 m = 18 mm.
  EXPECT_GT(error(uncorrected.scene.objects[0]), 0.012);
}

TEST_F(PerceptionTest, SmallestCylindersAreFoundAndPlaced) {
  // 3 cm cylinders, the task's smallest objects: markers of 19 mm, 2.5 px per cell.
  scene::SceneState truth;
  const double places[][3] = {{-0.2, 0.15, 0.3},
                              {0.1, 0.05, -2.0},
                              {0.18, -0.2, 1.1},
                              {-0.05, -0.12, 2.7},
                              {-0.2, -0.05, -0.7}};
  for (int k = 0; k < 5; ++k) {
    truth.objects.push_back(make_object(k, scene::ShapeKind::kCylinder, 0.03, 0.03,
                                        0.04 + 0.005 * k, places[k][0], places[k][1], places[k][2],
                                        k == 0));
  }
  MarkerPerception perception = perception_for(truth);
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    perception.reset();
    const ObservedScene observed = perception.observe(frame_of(truth, seed));
    for (const auto& p : observed.problems) ADD_FAILURE() << "seed " << seed << ": " << p.detail;
    ASSERT_EQ(observed.scene.objects.size(), truth.objects.size()) << "seed " << seed;
    for (std::size_t k = 0; k < truth.objects.size(); ++k) {
      const auto& seen = observed.scene.objects[k];
      EXPECT_LT(std::hypot(seen.x - truth.objects[k].x, seen.y - truth.objects[k].y), 0.003);
      EXPECT_LT(std::abs(scene::wrap_angle(seen.yaw - truth.objects[k].yaw)), 0.06);
    }
  }
}

TEST_F(PerceptionTest, RegisteredButUnseenObjectIsLost) {
  const scene::SceneState truth = three_object_scene();
  scene::SceneState layout = truth;
  layout.objects.push_back(make_object(7, scene::ShapeKind::kBox, 0.04, 0.04, 0.04, 0.0, 0.0, 0.0));
  MarkerPerception perception = perception_for(layout);
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kLostObject, 7));
  EXPECT_EQ(observed.scene.objects.size(), 3u);
  EXPECT_FALSE(observed.trustworthy());
}

TEST_F(PerceptionTest, LostTargetIsNotTrustworthy) {
  scene::SceneState truth = three_object_scene();
  const scene::SceneState layout = truth;
  truth.objects.erase(truth.objects.begin());
  MarkerPerception perception = perception_for(layout);
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kLostObject, 0));
  EXPECT_FALSE(observed.trustworthy());
}

TEST_F(PerceptionTest, DuplicatedMarkerIsReportedAndNotUsed) {
  scene::SceneState truth = three_object_scene();
  truth.objects.push_back(
      make_object(1, scene::ShapeKind::kBox, 0.05, 0.05, 0.05, -0.18, -0.15, 0.0));
  MarkerPerception perception = perception_for(three_object_scene());
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kDuplicateMarker, 1));
  EXPECT_FALSE(has_problem(observed, ProblemKind::kLostObject, 1));
  for (const auto& o : observed.scene.objects) EXPECT_NE(o.id, 1);
  EXPECT_FALSE(observed.trustworthy());
}

TEST_F(PerceptionTest, ObjectOffTheTableIsImplausible) {
  scene::SceneState truth = three_object_scene();
  truth.objects[1] = make_object(1, scene::ShapeKind::kBox, 0.05, 0.05, 0.05, 0.36, -0.1, 0.3);
  // Beyond the +x edge (0.30), still in view: the cell's layout cannot hold it there.
  MarkerPerception perception = perception_for(truth);
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kOffTable, 1));
  EXPECT_EQ(observed.scene.objects.size(), 2u);
  EXPECT_FALSE(observed.trustworthy());
}

TEST_F(PerceptionTest, JumpFasterThanPhysicsAllowsIsRefusedUntilTimeExplainsIt) {
  scene::SceneState truth = three_object_scene();
  MarkerPerception perception = perception_for(truth);
  ASSERT_TRUE(perception.observe(frame_of(truth, 0)).trustworthy());
  // One frame later (33 ms): 8 mm is within 0.5 m/s * 33 ms + 5 mm; 60 mm is not.
  truth.objects[0].x += 0.008;
  const auto small_move = perception.observe(frame_of(truth, 1));
  EXPECT_TRUE(small_move.trustworthy());
  truth.objects[0].x += 0.06;
  const auto jump = perception.observe(frame_of(truth, 2));
  EXPECT_TRUE(has_problem(jump, ProblemKind::kTooFast, 0));
  EXPECT_FALSE(jump.trustworthy());
  // Four frames after the last accepted sighting the same place is physically reachable.
  const auto later = perception.observe(frame_of(truth, 5));
  EXPECT_TRUE(later.trustworthy());
}

TEST_F(PerceptionTest, CalibrationThatNoLongerFitsMeansTheCameraMoved) {
  const scene::SceneState truth = three_object_scene();
  hal::camera::CameraMount shifted = renderer_.config().mount;
  shifted.x_m += 0.01;
  const auto stale = hal::camera::PinholeCamera::from_mount(renderer_.config().intrinsics, shifted);
  MarkerPerception perception(PerceptionConfig{}, renderer_.config().table_markers,
                              calibration_from_camera(stale), registry_from_scene(truth));
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kCameraMoved, -1));
  EXPECT_GT(observed.table_reprojection_px, 5.0);
  EXPECT_FALSE(observed.trustworthy());
}

TEST_F(PerceptionTest, UnknownMarkerIsReportedButDoesNotBlock) {
  scene::SceneState truth = three_object_scene();
  const scene::SceneState layout = truth;
  truth.objects.push_back(
      make_object(9, scene::ShapeKind::kBox, 0.05, 0.05, 0.05, -0.2, -0.2, 0.0));
  MarkerPerception perception = perception_for(layout);
  const auto observed = perception.observe(frame_of(truth, 0));
  EXPECT_TRUE(has_problem(observed, ProblemKind::kUnknownMarker, 9));
  EXPECT_TRUE(observed.trustworthy());
}

TEST_F(PerceptionTest, RegistryRefusesCornerIdsAndIdsOutsideTheDictionary) {
  scene::SceneState corner = three_object_scene();
  corner.objects[1].id = renderer_.config().table_markers.corner_ids[0];
  EXPECT_THROW(perception_for(corner), std::invalid_argument);
  scene::SceneState outside = three_object_scene();
  outside.objects[1].id = 50;
  EXPECT_THROW(perception_for(outside), std::invalid_argument);
}

TEST_F(PerceptionTest, FrameOfAnotherResolutionOrEmptyIsABadFrameNotACrash) {
  const scene::SceneState truth = three_object_scene();
  MarkerPerception perception = perception_for(truth);
  Frame small = frame_of(truth, 0);
  cv::resize(small.image, small.image, cv::Size(320, 240));
  const auto observed = perception.observe(small);
  EXPECT_TRUE(has_problem(observed, ProblemKind::kBadFrame, -1));
  EXPECT_TRUE(observed.scene.objects.empty());
  EXPECT_FALSE(observed.trustworthy());
  EXPECT_TRUE(has_problem(perception.observe(Frame{}), ProblemKind::kBadFrame, -1));
}

TEST(PerceptionConfig, ShippedSectionLoadsAndBadValuesNameKeyAndValue) {
  const auto shipped =
      hal::perception::load_perception_config(std::string(RHP_CONFIG_DIR) + "/camera.yaml");
  EXPECT_DOUBLE_EQ(shipped.max_speed_mps, 0.5);
  EXPECT_DOUBLE_EQ(shipped.min_confidence, 0.5);
  const std::string data = RHP_TEST_DATA_DIR;
  try {
    (void)hal::perception::load_perception_config(data + "/bad_perception_speed.yaml");
    ADD_FAILURE() << "max_speed_mps 40 accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("perception.max_speed_mps"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("40"), std::string::npos) << e.what();
  }
  EXPECT_THROW(
      (void)hal::perception::load_perception_config(data + "/bad_perception_unknown_key.yaml"),
      config::ConfigError);
}

TEST_F(PerceptionTest, CaptureTimeAndSequenceComeFromTheFrame) {
  const scene::SceneState truth = three_object_scene();
  MarkerPerception perception = perception_for(truth);
  const auto observed = perception.observe(frame_of(truth, 4));
  EXPECT_EQ(observed.sequence, 4u);
  EXPECT_EQ(observed.capture_ns, 4 * kFramePeriodNs);
}

}  // namespace
}  // namespace rhp
