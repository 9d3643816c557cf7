// The camera's configuration, its pinhole model, the virtual camera's images and the calibration
// measured from them.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/pinhole_camera.h"
#include "rhp/hal/camera/virtual_camera.h"
#include "rhp/hal/perception/calibration.h"
#include "test_perception_support.h"

namespace rhp {
namespace {

using hal::camera::CameraConfig;
using hal::camera::load_camera_config;
using hal::camera::PinholeCamera;
using hal::camera::VirtualCameraRenderer;
using perception_test::shipped_camera;

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

/// The message load_camera_config throws for a fixture (empty if it loads).
std::string camera_error(const std::string& fixture) {
  try {
    (void)load_camera_config(data(fixture));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CameraConfig, ShippedFileLoadsWithItsValues) {
  const CameraConfig c = shipped_camera();
  EXPECT_EQ(c.intrinsics.width_px, 640);
  EXPECT_EQ(c.intrinsics.height_px, 480);
  EXPECT_DOUBLE_EQ(c.rate_hz, 30.0);
  EXPECT_DOUBLE_EQ(c.mount.z_m, 1.0);
  EXPECT_EQ(c.table_markers.dictionary, "4x4_50");
  EXPECT_EQ(c.table_markers.corner_ids[3], 49);
}

TEST(CameraConfig, OmittedKeysTakeDefaultsAndThePrincipalPointFollowsTheResolution) {
  const CameraConfig c = load_camera_config(data("good_camera_minimal.yaml"));
  EXPECT_DOUBLE_EQ(c.rate_hz, 60.0);
  EXPECT_EQ(c.intrinsics.width_px, 320);
  EXPECT_DOUBLE_EQ(c.intrinsics.cx_px, 159.5);
  EXPECT_DOUBLE_EQ(c.intrinsics.cy_px, 119.5);
  EXPECT_DOUBLE_EQ(c.effects.noise_sigma, CameraConfig{}.effects.noise_sigma);
}

TEST(CameraConfig, BadValuesNameKeyAndValue) {
  const struct {
    const char* fixture;
    const char* key;
    const char* value;
  } cases[] = {
      {"bad_camera_noise.yaml", "camera.effects.noise_sigma", "80"},
      {"bad_camera_light_order.yaml", "camera.effects.light_min", "1.2"},
      {"bad_camera_corner_ids.yaml", "camera.table_markers.corner_ids", "2"},
      {"bad_camera_unknown_key.yaml", "z_meters", ""},
      {"bad_camera_principal_point.yaml", "camera.intrinsics.cx_px", "700"},
      {"bad_camera_dictionary.yaml", "camera.table_markers.dictionary", "7x7_1000"},
      {"bad_camera_tilt.yaml", "camera.mount.pitch_rad", "0.9"},
  };
  for (const auto& c : cases) {
    const std::string message = camera_error(c.fixture);
    ASSERT_FALSE(message.empty()) << c.fixture << " was accepted";
    EXPECT_NE(message.find(c.key), std::string::npos) << c.fixture << ": " << message;
    EXPECT_NE(message.find(c.value), std::string::npos) << c.fixture << ": " << message;
  }
}

TEST(PinholeCamera, CastingAProjectedPointBackOntoItsPlaneReturnsIt) {
  hal::camera::CameraMount mount;
  mount.x_m = 0.03;
  mount.roll_rad = 0.05;
  mount.pitch_rad = -0.04;
  mount.yaw_rad = 0.7;
  const PinholeCamera camera = PinholeCamera::from_mount(hal::camera::Intrinsics{}, mount);
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.1, -0.2, 0.0), Eigen::Vector3d(-0.25, 0.2, 0.06)}) {
    const auto pixel = camera.project(p);
    ASSERT_TRUE(pixel.has_value());
    const auto back = camera.cast_to_plane(*pixel, p.z());
    ASSERT_TRUE(back.has_value());
    EXPECT_LT((*back - p).norm(), 1e-9);
  }
  // Straight down from the nominal camera: the table centre is the principal point, +x is +u,
  // +y is -v.
  const PinholeCamera nominal = PinholeCamera::from_mount(hal::camera::Intrinsics{}, {});
  const auto centre = *nominal.project(Eigen::Vector3d::Zero());
  EXPECT_NEAR(centre.x(), 319.5, 1e-9);
  EXPECT_NEAR(centre.y(), 239.5, 1e-9);
  const auto right_up = *nominal.project(Eigen::Vector3d(0.1, 0.1, 0.0));
  EXPECT_GT(right_up.x(), centre.x());
  EXPECT_LT(right_up.y(), centre.y());
  EXPECT_FALSE(nominal.project(Eigen::Vector3d(0.0, 0.0, 2.0)).has_value());  // behind it
}

TEST(VirtualCamera, SameSeedSameImageOtherSeedOtherNoise) {
  const VirtualCameraRenderer renderer(shipped_camera());
  const auto scene = perception_test::three_object_scene();
  const cv::Mat a = renderer.render(scene, 7);
  const cv::Mat b = renderer.render(scene, 7);
  const cv::Mat c = renderer.render(scene, 8);
  ASSERT_EQ(a.size(), cv::Size(640, 480));
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
  // Different only by noise of sigma 2: the mean absolute difference is small.
  EXPECT_LT(cv::norm(a, c, cv::NORM_L1) / static_cast<double>(a.total() * 3), 4.0);
}

TEST(VirtualCamera, EffectsFollowTheConfig) {
  CameraConfig clean = shipped_camera();
  clean.effects.noise_sigma = 0.0;
  clean.effects.blur_sigma_px = 0.0;
  clean.effects.light_min = 1.0;
  clean.effects.light_max = 1.0;
  const VirtualCameraRenderer flat(clean);
  const auto scene = perception_test::three_object_scene();
  // Without noise the seed does not matter.
  EXPECT_EQ(cv::norm(flat.render(scene, 1), flat.render(scene, 2), cv::NORM_INF), 0.0);
  // The lighting gradient rises along light_direction_rad: with direction 0 (towards +u) the
  // table's right part is brighter than its left part, by about light_max / light_min.
  CameraConfig lit = clean;
  lit.effects.light_min = 0.6;
  lit.effects.light_max = 1.0;
  lit.effects.light_direction_rad = 0.0;
  const cv::Mat image = VirtualCameraRenderer(lit).render_empty_table(1);
  const double left = cv::mean(image(cv::Rect(150, 200, 40, 80)))[0];
  const double right = cv::mean(image(cv::Rect(450, 200, 40, 80)))[0];
  EXPECT_GT(right / left, 1.2);
  // Blur softens edges: the gradient energy (L2) drops; its L1 is kept by a blurred step.
  CameraConfig blurred = clean;
  blurred.effects.blur_sigma_px = 2.0;
  const auto variation = [](const cv::Mat& m) {
    cv::Mat dx;
    cv::Sobel(m, dx, CV_32F, 1, 0);
    return cv::norm(dx, cv::NORM_L2);
  };
  EXPECT_LT(variation(VirtualCameraRenderer(blurred).render(scene, 1)),
            0.7 * variation(flat.render(scene, 1)));
}

TEST(VirtualCamera, TallObjectTopIsDrawnWhereThePerspectiveProjectionPutsIt) {
  CameraConfig config = shipped_camera();
  config.effects.noise_sigma = 0.0;
  config.effects.blur_sigma_px = 0.0;
  const VirtualCameraRenderer renderer(config);
  scene::SceneState scene;
  scene.objects.push_back(perception_test::make_object(0, scene::ShapeKind::kBox, 0.06, 0.06, 0.06,
                                                       0.2, 0.15, 0.0, true));
  const cv::Mat image = renderer.render(scene, 1);
  // The top face's white margin (just inside its corner) is at the projection of the top
  // corner, not of the footprint's corner (which lies further inwards, towards the axis).
  const Eigen::Vector3d inside_top(0.2 + 0.028, 0.15 + 0.028, 0.06);
  const auto top_pixel = *renderer.camera().project(inside_top);
  const cv::Vec3b top = image.at<cv::Vec3b>(static_cast<int>(std::lround(top_pixel.y())),
                                            static_cast<int>(std::lround(top_pixel.x())));
  EXPECT_GT(top[0], 190) << "expected the white top face";
  // A straight-down (orthographic) drawing would put the top at the footprint's corner, 13 px
  // further in (towards the optical axis): there the marker's black border lies.
  const auto footprint_pixel = *renderer.camera().project(Eigen::Vector3d(0.228, 0.178, 0.0));
  EXPECT_GT((top_pixel - footprint_pixel).norm(), 10.0);
}

TEST(Calibration, RecoversTheRenderedCameraPose) {
  const VirtualCameraRenderer renderer(shipped_camera());
  std::vector<cv::Mat> frames;
  for (std::uint64_t seed = 1; seed <= 5; ++seed)
    frames.push_back(renderer.render_empty_table(seed));
  const auto c = hal::perception::calibrate_from_frames(frames, renderer.config().intrinsics,
                                                        renderer.config().table_markers);
  EXPECT_EQ(c.frames_used, 5);
  EXPECT_EQ(c.corners_used, 5 * 16);
  // Stated tolerance: camera position within 5 mm, orientation within 0.1 degree.
  EXPECT_LT((c.camera_position_m - renderer.camera().position_m()).norm(), 0.005);
  const Eigen::AngleAxisd rotation_error(c.table_from_camera.transpose() *
                                         renderer.camera().table_from_camera());
  EXPECT_LT(std::abs(rotation_error.angle()), 0.1 * M_PI / 180.0);
  EXPECT_LT(c.rms_reprojection_px, 0.5);
  // The homography maps the principal point where the true camera's ray meets the table.
  const Eigen::Vector3d h = c.image_to_table * Eigen::Vector3d(319.5, 239.5, 1.0);
  const auto truth = *renderer.camera().cast_to_plane(Eigen::Vector2d(319.5, 239.5), 0.0);
  EXPECT_LT((h.head<2>() / h.z() - truth.head<2>()).norm(), 0.002);
}

TEST(Calibration, SavedFileLoadsBackTheSameCalibration) {
  const VirtualCameraRenderer renderer(shipped_camera());
  const auto c = hal::perception::calibrate_from_frames({renderer.render_empty_table(3)},
                                                        renderer.config().intrinsics,
                                                        renderer.config().table_markers);
  const std::string path = ::testing::TempDir() + "/calibration_roundtrip.yaml";
  hal::perception::save_calibration(c, path);
  const auto loaded = hal::perception::load_calibration(path);
  std::remove(path.c_str());
  EXPECT_LT((loaded.table_from_camera - c.table_from_camera).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((loaded.camera_position_m - c.camera_position_m).norm(), 1e-12);
  EXPECT_LT((loaded.image_to_table - c.image_to_table).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(loaded.intrinsics.width_px, 640);
  EXPECT_EQ(loaded.corners_used, c.corners_used);
}

TEST(Calibration, BadFilesAreRefusedWithTheKey) {
  for (const auto& [fixture, key] :
       {std::pair{"bad_calibration_rotation.yaml", "table_from_camera"},
        std::pair{"bad_calibration_missing_position.yaml", "camera_position_m"}}) {
    try {
      (void)hal::perception::load_calibration(data(fixture));
      ADD_FAILURE() << fixture << " was accepted";
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

TEST(Calibration, FramesWithoutTheCornerMarkersAreRefused) {
  const auto config = shipped_camera();
  const cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  EXPECT_THROW((void)hal::perception::calibrate_from_frames({blank}, config.intrinsics,
                                                            config.table_markers),
               hal::perception::CalibrationError);
  const cv::Mat small(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  EXPECT_THROW((void)hal::perception::calibrate_from_frames({small}, config.intrinsics,
                                                            config.table_markers),
               hal::perception::CalibrationError);
}

}  // namespace
}  // namespace rhp
