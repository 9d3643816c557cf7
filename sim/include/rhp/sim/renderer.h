#pragma once
// Top-down renderings of a SceneState (OpenCV).
//
// The abstract image is what the learned heuristic reads: a square, colour-labelled view of the
// table and a margin around it, each class in one flat colour (no anti-aliasing, so classes never
// blend): outside the table, table, target region, clutter, target, gripper fingers. The pretty
// image is a larger anti-aliased render for episode videos and reports.

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rhp/sim/types.h"

namespace rhp::sim {

/// Class colours of the abstract image (BGR).
struct AbstractPalette {
  static cv::Vec3b outside() { return {0, 0, 0}; }
  static cv::Vec3b table() { return {128, 128, 128}; }
  static cv::Vec3b region() { return {0, 200, 0}; }
  static cv::Vec3b clutter() { return {255, 0, 0}; }
  static cv::Vec3b target() { return {0, 0, 255}; }
  static cv::Vec3b gripper() { return {0, 255, 255}; }
};

struct RenderConfig {
  int abstract_size_px = 64;
  double view_size_m = 0.8;  ///< side of the square area shown, centred on the table
  int pretty_size_px = 480;
};

class Renderer {
 public:
  explicit Renderer(const RenderConfig& config = {});

  /// Abstract image, CV_8UC3, abstract_size_px square. Reuses `out`'s buffer.
  void render_abstract(const SceneState& state, cv::Mat& out) const;
  [[nodiscard]] cv::Mat render_abstract(const SceneState& state) const;
  /// Pretty image, CV_8UC3, pretty_size_px square, with a caption line at the top.
  [[nodiscard]] cv::Mat render_pretty(const SceneState& state, const std::string& caption) const;

  /// Pixel (column, row) of a world point in an image of `size_px`.
  [[nodiscard]] cv::Point2d to_pixel(double x, double y, int size_px) const;
  [[nodiscard]] const RenderConfig& config() const { return config_; }

 private:
  void draw(const SceneState& state, cv::Mat& image, bool pretty) const;
  RenderConfig config_;
};

/// Writes `frames` as one PNG grid, `columns` wide, each tile scaled to `tile_px`. Returns false
/// if the file could not be written.
bool write_contact_sheet(const std::string& path, const std::vector<cv::Mat>& frames, int columns,
                         int tile_px);

/// Writes frames to a video file (MJPG in .avi — always available in OpenCV's own encoder).
class VideoRecorder {
 public:
  /// Throws std::runtime_error if the file cannot be opened for writing.
  VideoRecorder(const std::string& path, int size_px, double fps);
  void add(const cv::Mat& frame, int repeat = 1);
  void close();
  [[nodiscard]] int frames() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace rhp::sim
