#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "rhp/sim/renderer.h"

namespace rhp::sim {
namespace {

SceneState known_scene() {
  SceneState s;
  s.table_size_x = 0.6;
  s.table_size_y = 0.6;
  s.region_x = -0.2;
  s.region_y = 0.2;
  s.region_radius = 0.06;
  SceneObject target;
  target.shape = ShapeKind::kBox;
  target.size_x = target.size_y = 0.05;
  target.x = 0.2;
  target.y = -0.2;
  target.is_target = true;
  SceneObject clutter;
  clutter.shape = ShapeKind::kCylinder;
  clutter.size_x = clutter.size_y = 0.05;
  clutter.x = -0.2;
  clutter.y = -0.2;
  s.objects = {target, clutter};
  s.gripper.x = 0.0;
  s.gripper.y = 0.0;
  s.gripper.yaw = 0.0;
  s.gripper.jaw_gap = 0.1;
  s.finger_length = 0.04;
  s.finger_width = 0.02;
  return s;
}

cv::Vec3b at(const cv::Mat& image, const Renderer& r, double x, double y) {
  const cv::Point2d p = r.to_pixel(x, y, image.rows);
  return image.at<cv::Vec3b>(static_cast<int>(p.y), static_cast<int>(p.x));
}

TEST(Renderer, AbstractImageHasEachClassColourWhereItBelongs) {
  const Renderer renderer;
  const cv::Mat image = renderer.render_abstract(known_scene());
  ASSERT_EQ(image.rows, 64);
  ASSERT_EQ(image.cols, 64);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(at(image, renderer, 0.38, 0.38), AbstractPalette::outside());
  EXPECT_EQ(at(image, renderer, 0.0, -0.25), AbstractPalette::table());
  EXPECT_EQ(at(image, renderer, -0.2, 0.2), AbstractPalette::region());
  EXPECT_EQ(at(image, renderer, 0.2, -0.2), AbstractPalette::target());
  EXPECT_EQ(at(image, renderer, -0.2, -0.2), AbstractPalette::clutter());
  // Fingers at y = ±(gap/2 + width/2) = ±0.06; nothing between them.
  EXPECT_EQ(at(image, renderer, 0.0, 0.06), AbstractPalette::gripper());
  EXPECT_EQ(at(image, renderer, 0.0, -0.06), AbstractPalette::gripper());
  EXPECT_EQ(at(image, renderer, 0.0, 0.0), AbstractPalette::table());
}

TEST(Renderer, AbstractImageUsesOnlyPaletteColours) {
  const Renderer renderer;
  SceneState s = known_scene();
  s.objects[0].yaw = 0.7;  // rotated edges must not blend colours
  s.gripper.yaw = 0.3;
  const cv::Mat image = renderer.render_abstract(s);
  const std::vector<cv::Vec3b> palette = {AbstractPalette::outside(), AbstractPalette::table(),
                                          AbstractPalette::region(),  AbstractPalette::clutter(),
                                          AbstractPalette::target(),  AbstractPalette::gripper()};
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c)
      ASSERT_NE(std::find(palette.begin(), palette.end(), image.at<cv::Vec3b>(r, c)), palette.end())
          << "pixel " << r << "," << c;
}

TEST(Renderer, GripperRotationMovesTheFingers) {
  const Renderer renderer;
  SceneState s = known_scene();
  s.gripper.yaw = M_PI / 2.0;  // fingers now at x = ∓0.06
  const cv::Mat image = renderer.render_abstract(s);
  EXPECT_EQ(at(image, renderer, -0.06, 0.0), AbstractPalette::gripper());
  EXPECT_EQ(at(image, renderer, 0.0, 0.06), AbstractPalette::table());
}

TEST(Renderer, SizesAreConfigurableAndPrettyRenderIsLarger) {
  RenderConfig config;
  config.abstract_size_px = 96;
  config.pretty_size_px = 320;
  const Renderer renderer(config);
  EXPECT_EQ(renderer.render_abstract(known_scene()).rows, 96);
  const cv::Mat pretty = renderer.render_pretty(known_scene(), "caption");
  EXPECT_EQ(pretty.rows, 320);
  EXPECT_EQ(pretty.cols, 320);
  RenderConfig bad;
  bad.abstract_size_px = 2;
  EXPECT_THROW(Renderer{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace rhp::sim

namespace rhp::sim {
namespace {

TEST(Renderer, ContactSheetTilesFramesIntoAGrid) {
  const Renderer renderer;
  std::vector<cv::Mat> frames(7, renderer.render_pretty(known_scene(), ""));
  const std::string path = ::testing::TempDir() + "/sheet.png";
  ASSERT_TRUE(write_contact_sheet(path, frames, 3, 50));
  const cv::Mat sheet = cv::imread(path);
  EXPECT_EQ(sheet.cols, 150);
  EXPECT_EQ(sheet.rows, 150);
  EXPECT_FALSE(write_contact_sheet(path, {}, 3, 50));
}

}  // namespace
}  // namespace rhp::sim
