// The abstract image and state features on constructed scenes. Expected pixels are worked out by
// hand from the pixel convention in image.h: with the default spec (64 px over 0.8 m) a pixel is
// 12.5 mm, column c covers x in [-0.4 + c 0.0125, -0.4 + (c + 1) 0.0125), row r covers
// y in (0.4 - (r + 1) 0.0125, 0.4 - r 0.0125].
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "rhp/heuristic/learned/image.h"

namespace rhp::heuristic {
namespace {

constexpr double kPixel = 0.0125;

sim::SceneObject box(double x, double y, double yaw, double sx, double sy, bool target) {
  sim::SceneObject o;
  o.shape = sim::ShapeKind::kBox;
  o.size_x = sx;
  o.size_y = sy;
  o.height = 0.05;
  o.x = x;
  o.y = y;
  o.yaw = yaw;
  o.is_target = target;
  return o;
}

sim::SceneObject cylinder(double x, double y, double diameter) {
  sim::SceneObject o = box(x, y, 0.0, diameter, diameter, false);
  o.shape = sim::ShapeKind::kCylinder;
  return o;
}

/// A scene with nothing on the table: the gripper far outside the view, the region tiny.
sim::SceneState empty_scene() {
  sim::SceneState s;
  s.region_x = 0.0;
  s.region_y = 0.0;
  s.region_radius = 0.0;
  s.gripper.x = 5.0;
  s.gripper.y = 5.0;
  return s;
}

class Image {
 public:
  Image(const sim::SceneState& state, const ImageSpec& spec)
      : spec_(spec), pixels_(render_image(state, spec)) {}
  [[nodiscard]] float at(ImageChannel channel, int row, int column) const {
    return pixels_[index(channel) + static_cast<std::size_t>(row * spec_.size_px + column)];
  }
  [[nodiscard]] double sum(ImageChannel channel) const {
    const std::size_t begin = index(channel);
    const std::size_t n = static_cast<std::size_t>(spec_.size_px * spec_.size_px);
    return std::accumulate(pixels_.begin() + static_cast<std::ptrdiff_t>(begin),
                           pixels_.begin() + static_cast<std::ptrdiff_t>(begin + n), 0.0);
  }
  [[nodiscard]] const std::vector<float>& pixels() const { return pixels_; }

 private:
  [[nodiscard]] std::size_t index(ImageChannel channel) const {
    for (std::size_t k = 0; k < spec_.channels.size(); ++k) {
      if (spec_.channels[k] == channel)
        return k * static_cast<std::size_t>(spec_.size_px * spec_.size_px);
    }
    ADD_FAILURE() << "channel not in spec";
    return 0;
  }
  ImageSpec spec_;
  std::vector<float> pixels_;
};

TEST(AbstractImage, DefaultSpecIsSixtyFourPixelsOfTwelveAndAHalfMillimetres) {
  const ImageSpec spec;
  EXPECT_EQ(spec.size_px, 64);
  EXPECT_DOUBLE_EQ(spec.resolution_m_per_px(), kPixel);
  EXPECT_EQ(spec.channel_count(), 5);
  EXPECT_EQ(spec.element_count(), 5 * 64 * 64);
  EXPECT_NO_THROW(validate(spec));
}

TEST(AbstractImage, TableChannelCoversTheTableAndItsEdgesLieOnPixelBoundaries) {
  // The 0.6 m table spans x, y in [-0.3, 0.3]: columns and rows 8..55 (48 x 48 pixels).
  const Image image(empty_scene(), ImageSpec{});
  EXPECT_EQ(image.at(ImageChannel::kTable, 8, 8), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 55, 55), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 7, 30), 0.0f) << "beyond the far (+y) edge";
  EXPECT_EQ(image.at(ImageChannel::kTable, 56, 30), 0.0f) << "beyond the near (-y) edge";
  EXPECT_EQ(image.at(ImageChannel::kTable, 30, 7), 0.0f) << "beyond the -x edge";
  EXPECT_EQ(image.at(ImageChannel::kTable, 30, 56), 0.0f) << "beyond the +x edge";
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kTable), 48.0 * 48.0);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kTarget), 0.0);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kGripper), 0.0) << "the gripper is outside the view";
}

TEST(AbstractImage, AlignedBoxFillsExactlyItsPixels) {
  // 5 cm box centred at (0.025, 0): x in [0, 0.05] = columns 32..35, y in [-0.025, 0.025] = rows
  // 30..33.
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.025, 0.0, 0.0, 0.05, 0.05, true));
  const Image image(s, ImageSpec{});
  for (int r = 30; r <= 33; ++r) {
    for (int c = 32; c <= 35; ++c) EXPECT_EQ(image.at(ImageChannel::kTarget, r, c), 1.0f) << r << c;
  }
  EXPECT_EQ(image.at(ImageChannel::kTarget, 29, 32), 0.0f);
  EXPECT_EQ(image.at(ImageChannel::kTarget, 34, 35), 0.0f);
  EXPECT_EQ(image.at(ImageChannel::kTarget, 31, 31), 0.0f);
  EXPECT_EQ(image.at(ImageChannel::kTarget, 31, 36), 0.0f);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kTarget), 16.0);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kClutter), 0.0) << "the target is not clutter";
}

TEST(AbstractImage, EdgeThroughTheMiddleOfAPixelGivesHalfItsArea) {
  // Shifted by half a pixel: x in [0.00625, 0.05625]: columns 32 and 36 half covered.
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.025 + kPixel / 2.0, 0.0, 0.0, 0.05, 0.05, false));
  const Image image(s, ImageSpec{});
  EXPECT_EQ(image.at(ImageChannel::kClutter, 31, 32), 0.5f);
  EXPECT_EQ(image.at(ImageChannel::kClutter, 31, 33), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kClutter, 31, 36), 0.5f);
  EXPECT_EQ(image.at(ImageChannel::kClutter, 31, 37), 0.0f);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kClutter), 16.0) << "the area is unchanged";
}

TEST(AbstractImage, DiscsAndRotatedBoxesKeepTheirArea) {
  // Cylinder of radius 5 cm at (-0.1, 0.1): area pi r^2 = 50.27 pixels; its centre (-0.1, 0.1)
  // is the corner of pixels (23..24, 23..24), all four well inside.
  sim::SceneState s = empty_scene();
  s.objects.push_back(cylinder(-0.1, 0.1, 0.1));
  // Target box 6 x 4 cm at 45 degrees: 15.36 pixels. Centre (0.15, -0.15) = corner of pixels
  // (43..44, 43..44); the corners of its axis-aligned bounding box (+-3.5 cm) are empty.
  s.objects.insert(s.objects.begin(), box(0.15, -0.15, M_PI / 4.0, 0.06, 0.04, true));
  s.region_x = 0.2;
  s.region_y = 0.2;
  s.region_radius = 0.05;
  const Image image(s, ImageSpec{});
  // Supersampled areas err by at most about half a sample spacing along the perimeter: the disc
  // (perimeter 0.314 m) and the box (0.2 m) within 0.314 m x 1.5625 mm = 3.1 pixels and 2.0
  // pixels at 4 x 4 samples per pixel, 0.8 and 0.5 at 16 x 16.
  const double disc_px = M_PI * 0.05 * 0.05 / (kPixel * kPixel);
  const double box_px = 0.06 * 0.04 / (kPixel * kPixel);
  auto bound_px = [](double perimeter, int supersampling) {
    return perimeter * kPixel / supersampling / 2.0 / (kPixel * kPixel);
  };
  EXPECT_NEAR(image.sum(ImageChannel::kClutter), disc_px, bound_px(M_PI * 0.1, 4));
  EXPECT_NEAR(image.sum(ImageChannel::kTarget), box_px, bound_px(0.2, 4));
  ImageSpec fine;
  fine.supersampling = 16;
  const Image fine_image(s, fine);
  EXPECT_NEAR(fine_image.sum(ImageChannel::kClutter), disc_px, bound_px(M_PI * 0.1, 16));
  EXPECT_NEAR(fine_image.sum(ImageChannel::kTarget), box_px, bound_px(0.2, 16));
  EXPECT_EQ(image.at(ImageChannel::kClutter, 23, 23), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kClutter, 24, 24), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kClutter, 20, 20), 0.0f) << "outside the disc, inside its box";
  EXPECT_EQ(image.at(ImageChannel::kTarget, 43, 43), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTarget, 41, 41), 0.0f) << "bounding-box corner";
  // Region disc at (0.2, 0.2), centre on the corner of pixels (15..16, 48..49).
  EXPECT_NEAR(image.sum(ImageChannel::kRegion), disc_px, bound_px(M_PI * 0.1, 4));
  EXPECT_EQ(image.at(ImageChannel::kRegion, 15, 48), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kRegion, 16, 49), 1.0f);
  for (float v : image.pixels()) {
    ASSERT_GE(v, 0.0f);
    ASSERT_LE(v, 1.0f);
  }
}

TEST(AbstractImage, GripperFingersLeaveTheJawGapEmpty) {
  // Gripper at (0.1, -0.1) facing +x, 5 cm gap, fingers 2.5 cm long and 1.25 cm thick: finger
  // centres at y = -0.1 +- (0.025 + 0.00625); each spans x in [0.0875, 0.1125] (columns 39, 40)
  // and one row: y in [-0.075, -0.0625] is row 37, y in [-0.1375, -0.125] row 42.
  sim::SceneState s = empty_scene();
  s.gripper.x = 0.1;
  s.gripper.y = -0.1;
  s.gripper.yaw = 0.0;
  s.gripper.jaw_gap = 0.05;
  s.finger_length = 0.025;
  s.finger_width = kPixel;
  const Image image(s, ImageSpec{});
  for (int c : {39, 40}) {
    EXPECT_EQ(image.at(ImageChannel::kGripper, 37, c), 1.0f);
    EXPECT_EQ(image.at(ImageChannel::kGripper, 42, c), 1.0f);
    for (int r = 38; r <= 41; ++r) EXPECT_EQ(image.at(ImageChannel::kGripper, r, c), 0.0f) << r;
  }
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kGripper), 4.0);
}

TEST(AbstractImage, DroppedObjectsAreNotDrawn) {
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.025, 0.0, 0.0, 0.05, 0.05, true));
  s.objects.push_back(box(-0.1, -0.1, 0.0, 0.05, 0.05, false));
  s.objects.back().dropped = true;
  const Image image(s, ImageSpec{});
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kTarget), 16.0);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kClutter), 0.0);
}

TEST(AbstractImage, TargetFrameCentresTheViewOnTheTarget) {
  // Target at (0.1, -0.05): the table's +x edge (0.3) is 0.2 right of the centre, column 48;
  // its +y edge 0.35 above, row 4; its -y edge 0.25 below, row 52.
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.1, -0.05, 0.0, 0.025, 0.025, true));
  ImageSpec spec;
  spec.frame = ImageFrame::kTarget;
  const Image image(s, spec);
  EXPECT_EQ(image.at(ImageChannel::kTable, 30, 47), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 30, 48), 0.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 3, 30), 0.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 4, 30), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 51, 30), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTable, 52, 30), 0.0f);
  // The 2.5 cm target at the centre: rows and columns 31, 32.
  EXPECT_EQ(image.at(ImageChannel::kTarget, 31, 31), 1.0f);
  EXPECT_EQ(image.at(ImageChannel::kTarget, 32, 32), 1.0f);
  EXPECT_DOUBLE_EQ(image.sum(ImageChannel::kTarget), 4.0);
}

TEST(AbstractImage, ChannelOrderFollowsTheSpec) {
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.025, 0.0, 0.0, 0.05, 0.05, true));
  ImageSpec spec;
  spec.channels = {ImageChannel::kTarget};
  const std::vector<float> pixels = render_image(s, spec);
  ASSERT_EQ(pixels.size(), 64u * 64u);
  EXPECT_DOUBLE_EQ(std::accumulate(pixels.begin(), pixels.end(), 0.0), 16.0);
  spec.channels = {ImageChannel::kTarget, ImageChannel::kTarget};
  EXPECT_THROW(validate(spec), std::invalid_argument);
}

TEST(StateFeatures, GripperFrameOffsetsAndFlags) {
  // Gripper at (0.1, 0) facing +y (yaw 90 degrees); target at (0.1, 0.2) is 0.2 m straight
  // ahead; region at (-0.1, 0) is 0.2 m to the gripper's left. Scale: 1 / 0.4 m.
  sim::SceneState s = empty_scene();
  s.objects.push_back(box(0.1, 0.2, 0.0, 0.04, 0.04, true));
  s.objects.push_back(box(-0.2, -0.2, 0.0, 0.04, 0.04, false));
  s.region_x = -0.1;
  s.region_y = 0.0;
  s.gripper.x = 0.1;
  s.gripper.y = 0.0;
  s.gripper.yaw = M_PI / 2.0;
  s.gripper.jaw_gap = 0.04;
  s.jaw_open_gap = 0.08;
  s.gripper.jaw_closed = true;
  s.gripper.grasped = 1;
  std::vector<float> f(static_cast<std::size_t>(state_feature_count()));
  ASSERT_EQ(f.size(), 12u);
  state_features(s, ImageSpec{}, f.data());
  EXPECT_NEAR(f[0], 0.25, 1e-7);  // gripper_x = 0.1 / 0.4
  EXPECT_NEAR(f[1], 0.0, 1e-7);
  EXPECT_NEAR(f[2], 0.0, 1e-7);  // cos 90
  EXPECT_NEAR(f[3], 1.0, 1e-7);  // sin 90
  EXPECT_NEAR(f[4], 0.5, 1e-7);  // half open
  EXPECT_EQ(f[5], 1.0f);
  EXPECT_EQ(f[6], 0.0f) << "holding clutter, not the target";
  EXPECT_EQ(f[7], 1.0f);
  EXPECT_NEAR(f[8], 0.5, 1e-7);  // target 0.2 m forward
  EXPECT_NEAR(f[9], 0.0, 1e-7);
  EXPECT_NEAR(f[10], 0.0, 1e-7);
  EXPECT_NEAR(f[11], 0.5, 1e-7);  // region 0.2 m to the left
  EXPECT_EQ(state_feature_names()[11], "region_left");
}

}  // namespace
}  // namespace rhp::heuristic
