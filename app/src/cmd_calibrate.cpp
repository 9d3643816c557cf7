// `rhp calibrate`: the camera-to-table calibration from frames of the empty table. Detects the
// table's corner markers (config/camera.yaml `camera.table_markers`) in every frame, solves the
// camera's pose in the table frame over all of them (intrinsics from the camera file), and writes
// the calibration YAML that perception loads (rhp/hal/perception/calibration.h).
//
//   rhp calibrate --video empty_table.avi --out calibration.yaml
//   rhp calibrate --images frames/ --frames 20 --out calibration.yaml
//   rhp calibrate --virtual --out calibration.yaml    # the virtual camera; prints its error
//
// Exit codes: 0 written; 1 calibration failed (markers not seen, file not writable); 2 bad
// arguments or configuration.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "rhp/app/command.h"
#include "rhp/config/reader.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame_source.h"
#include "rhp/hal/perception/calibration.h"
#include "rhp/lockfree/clock.h"

namespace {

namespace camera = rhp::hal::camera;
namespace perception = rhp::hal::perception;

struct Options {
  std::string camera_file;
  std::string video;
  std::string stamps;
  std::string images;
  bool virtual_camera = false;
  int frames = 10;
  std::string out;
};

std::vector<cv::Mat> frames_from_source(camera::FrameSource& source, int count) {
  std::vector<cv::Mat> frames;
  while (static_cast<int>(frames.size()) < count) {
    camera::FrameResult r = source.next(5 * rhp::lockfree::kNsPerSecond);
    if (r.status == camera::FrameStatus::kFrame) {
      frames.push_back(r.frame.image);
    } else if (r.status == camera::FrameStatus::kTimeout) {
      continue;
    } else {
      if (r.status == camera::FrameStatus::kError) {
        std::cerr << "rhp calibrate: " << source.describe() << ": " << r.error << "\n";
      }
      break;
    }
  }
  return frames;
}

std::vector<cv::Mat> frames_from_directory(const std::string& directory, int count) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(directory, ec)) {
    throw camera::CameraError("image directory '" + directory + "': not a directory");
  }
  std::vector<fs::path> paths;
  for (const auto& entry : fs::directory_iterator(directory)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp")
      paths.push_back(entry.path());
  }
  std::sort(paths.begin(), paths.end());
  std::vector<cv::Mat> frames;
  for (const auto& path : paths) {
    if (static_cast<int>(frames.size()) >= count) break;
    cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
    if (image.empty())
      throw camera::CameraError("image '" + path.string() + "': cannot be decoded");
    frames.push_back(image);
  }
  return frames;
}

int run_calibrate(const Options& o) {
  const int sources =
      (o.video.empty() ? 0 : 1) + (o.images.empty() ? 0 : 1) + (o.virtual_camera ? 1 : 0);
  if (sources != 1) {
    std::cerr << "rhp calibrate: give exactly one of --video, --images, --virtual\n";
    return 2;
  }
  camera::CameraConfig config;
  try {
    config = camera::load_camera_config(o.camera_file);
  } catch (const rhp::config::ConfigError& e) {
    std::cerr << "rhp calibrate: " << e.what() << "\n";
    return 2;
  }
  std::vector<cv::Mat> frames;
  std::unique_ptr<camera::VirtualCameraSource> virtual_source;
  // The virtual camera runs on virtual time: no need to wait 1/rate per frame.
  rhp::lockfree::ManualClock virtual_clock;
  try {
    if (!o.video.empty()) {
      camera::VideoFileSource source(o.video, rhp::lockfree::monotonic_clock(),
                                     camera::VideoFileOptions{o.stamps, false});
      frames = frames_from_source(source, o.frames);
    } else if (!o.images.empty()) {
      frames = frames_from_directory(o.images, o.frames);
    } else {
      rhp::scene::SceneState empty;
      empty.table_size_x = config.table_markers.table_size_x_m;
      empty.table_size_y = config.table_markers.table_size_y_m;
      virtual_source = std::make_unique<camera::VirtualCameraSource>(
          config, [empty] { return empty; }, virtual_clock);
      frames = frames_from_source(*virtual_source, o.frames);
    }
  } catch (const camera::CameraError& e) {
    std::cerr << "rhp calibrate: " << e.what() << "\n";
    return 1;
  }
  if (frames.empty()) {
    std::cerr << "rhp calibrate: no frames to calibrate from\n";
    return 1;
  }
  perception::CameraCalibration calibration;
  try {
    calibration =
        perception::calibrate_from_frames(frames, config.intrinsics, config.table_markers);
    perception::save_calibration(calibration, o.out);
  } catch (const perception::CalibrationError& e) {
    std::cerr << "rhp calibrate: " << e.what() << "\n";
    return 1;
  }
  const Eigen::Vector3d& p = calibration.camera_position_m;
  std::cout << "calibrated from " << calibration.frames_used << " of " << frames.size()
            << " frames, " << calibration.corners_used << " marker corners\n"
            << "camera position (table frame): " << p.x() << " " << p.y() << " " << p.z() << " m\n"
            << "reprojection RMS: " << calibration.rms_reprojection_px << " px\n";
  if (virtual_source) {
    const auto& truth = virtual_source->renderer().camera();
    const Eigen::AngleAxisd rotation_error(calibration.table_from_camera.transpose() *
                                           truth.table_from_camera());
    std::cout << "against the virtual camera: position error "
              << (p - truth.position_m()).norm() * 1000.0 << " mm, rotation error "
              << std::abs(rotation_error.angle()) * 180.0 / M_PI << " deg\n";
  }
  std::cout << "written: " << o.out << "\n";
  return 0;
}

void setup(CLI::App& sub) {
  auto opts = std::make_shared<Options>();
  opts->camera_file = rhp::config::default_config_dir() + "/camera.yaml";
  sub.add_option("--camera", opts->camera_file,
                 "camera file (its camera: section: intrinsics, table markers)");
  sub.add_option("--video", opts->video, "video file of the empty table");
  sub.add_option("--stamps", opts->stamps, "timestamp sidecar of --video (optional)");
  sub.add_option("--images", opts->images,
                 "directory of images of the empty table (png, jpg, bmp)");
  sub.add_flag("--virtual", opts->virtual_camera, "render the empty table with the virtual camera");
  sub.add_option("--frames", opts->frames, "frames to use (1..1000)")->check(CLI::Range(1, 1000));
  sub.add_option("--out", opts->out, "calibration YAML to write")->required();
  sub.callback([opts] { rhp::app::set_exit_code(run_calibrate(*opts)); });
}

const bool kRegistered = rhp::app::register_command(
    {"calibrate", "Camera-to-table calibration from frames of the empty table", &setup});

}  // namespace
