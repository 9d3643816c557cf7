#pragma once
// One camera frame as every frame source delivers it.

#include <cstdint>
#include <opencv2/core.hpp>

namespace rhp::hal::camera {

struct Frame {
  cv::Mat image;  ///< CV_8UC3 BGR (or CV_8UC1 grey); empty only in a default-constructed Frame
  /// When the image was captured, on the runtime's lockfree::Clock (ns).
  std::int64_t capture_ns = 0;
  /// Counts every frame the camera produced, delivered or not: the first frame has sequence 0,
  /// and a gap means frames were dropped.
  std::uint64_t sequence = 0;
  /// Frames the source produced but never delivered, since it opened (cumulative).
  std::uint64_t dropped = 0;
};

}  // namespace rhp::hal::camera
