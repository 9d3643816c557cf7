// Perception benchmark: random layouts of 1-5 objects on the table (boxes and cylinders of the
// task generator's sizes, 3-6 cm, 4-6 cm tall, non-overlapping), rendered by the virtual camera
// with the camera file's noise, blur and lighting, then detected by MarkerPerception with a
// calibration measured by calibrate_from_frames from rendered empty-table frames (the pipeline of
// `rhp calibrate`, not the renderer's ground truth).
//
// Prints, against the rendered ground truth: position error p50/p95 (mm), yaw error p50/p95
// (rad), the share of objects detected, and per-frame latency p50/p95 (ms, one OpenCV thread) of
// MarkerPerception::observe, wall time and the thread's CPU time (on a loaded shared machine the
// two differ by what other processes took). Measured side by side on the same frames, interleaved:
// the bare cv::aruco::detectMarkers with OpenCV's default parameters (latency baseline), and the
// same detections cast onto the table plane instead of the top face (what the height correction
// buys).
//
//   build/bin/bench_perception                       # 300 scenes, seed 1
//   build/bin/bench_perception --scenes 1000 --seed 7 --json perception.json
//   build/bin/bench_perception --camera config/camera.yaml
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "rhp/config/reader.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/virtual_camera.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/lockfree/clock.h"
#include "rhp/scene/frames.h"

namespace {

using namespace rhp;

constexpr double kPi = 3.14159265358979323846;

struct Options {
  int scenes = 300;
  std::uint64_t seed = 1;
  std::string camera = config::default_config_dir() + "/camera.yaml";
  std::string json;
};

[[noreturn]] void usage(const char* message) {
  std::fprintf(stderr,
               "bench_perception: %s\nusage: bench_perception [--scenes N (1..100000)] [--seed S] "
               "[--camera FILE] [--json FILE]\n",
               message);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (i + 1 >= argc) usage(("missing value after " + arg).c_str());
    const std::string value = argv[++i];
    if (arg == "--scenes") {
      o.scenes = std::atoi(value.c_str());
      if (o.scenes < 1 || o.scenes > 100000) usage("--scenes must be in 1..100000");
    } else if (arg == "--seed") {
      o.seed = std::strtoull(value.c_str(), nullptr, 10);
    } else if (arg == "--camera") {
      o.camera = value;
    } else if (arg == "--json") {
      o.json = value;
    } else {
      usage(("unknown option " + arg).c_str());
    }
  }
  return o;
}

/// 1-5 objects, footprints apart by at least 1 cm (bounding circles), inside the table by 3.5 cm.
scene::SceneState random_layout(std::mt19937_64& rng, double table_x, double table_y) {
  std::uniform_int_distribution<int> count(1, 5);
  std::uniform_real_distribution<double> side(0.03, 0.06);
  std::uniform_real_distribution<double> height(0.04, 0.06);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  scene::SceneState s;
  s.table_size_x = table_x;
  s.table_size_y = table_y;
  const int n = count(rng);
  for (int attempt = 0; attempt < 1000 && static_cast<int>(s.objects.size()) < n; ++attempt) {
    scene::SceneObject o;
    o.shape = unit(rng) < 0.4 ? scene::ShapeKind::kCylinder : scene::ShapeKind::kBox;
    o.size_x = side(rng);
    o.size_y = o.shape == scene::ShapeKind::kCylinder ? o.size_x : side(rng);
    o.height = height(rng);
    o.z = o.height / 2.0;
    const double radius = std::hypot(o.size_x, o.size_y) / 2.0;
    const double margin = 0.035 + radius;
    o.x = (unit(rng) - 0.5) * (table_x - 2.0 * margin);
    o.y = (unit(rng) - 0.5) * (table_y - 2.0 * margin);
    o.yaw = (unit(rng) * 2.0 - 1.0) * kPi;
    bool clear = true;
    for (const auto& other : s.objects) {
      const double other_radius = std::hypot(other.size_x, other.size_y) / 2.0;
      clear = clear && std::hypot(o.x - other.x, o.y - other.y) > radius + other_radius + 0.01;
    }
    if (!clear) continue;
    o.id = static_cast<int>(s.objects.size());
    o.is_target = o.id == 0;
    s.objects.push_back(o);
  }
  return s;
}

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const double rank = q * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse(argc, argv);
  cv::setNumThreads(1);
  hal::camera::CameraConfig camera;
  try {
    camera = hal::camera::load_camera_config(options.camera);
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "bench_perception: %s\n", e.what());
    return 2;
  }
  const hal::camera::VirtualCameraRenderer renderer(camera);
  std::vector<cv::Mat> empty_frames;
  for (std::uint64_t k = 0; k < 10; ++k)
    empty_frames.push_back(renderer.render_empty_table(9000 + k));
  const auto calibration =
      hal::perception::calibrate_from_frames(empty_frames, camera.intrinsics, camera.table_markers);
  const double calibration_position_error_mm =
      (calibration.camera_position_m - renderer.camera().position_m()).norm() * 1000.0;

  hal::perception::MarkerPerception perception({}, camera.table_markers, calibration, {});
  hal::perception::MarkerPerception table_plane({}, camera.table_markers, calibration, {});
  const int dictionary_id = hal::camera::aruco_dictionary_id(camera.table_markers.dictionary);
  const auto default_parameters = cv::aruco::DetectorParameters::create();
  const auto dictionary = cv::aruco::getPredefinedDictionary(dictionary_id);

  std::mt19937_64 rng(options.seed);
  std::vector<double> position_error_mm;
  std::vector<double> yaw_error_rad;
  std::vector<double> plane_position_error_mm;
  std::vector<double> latency_ms;
  std::vector<double> cpu_ms;
  std::vector<double> baseline_latency_ms;
  int objects_total = 0;
  int objects_detected = 0;
  int frames_untrustworthy = 0;
  for (int k = 0; k < options.scenes; ++k) {
    const scene::SceneState truth = random_layout(rng, camera.table_markers.table_size_x_m,
                                                  camera.table_markers.table_size_y_m);
    const auto registry = hal::perception::registry_from_scene(truth);
    perception.set_registry(registry);
    auto flat_registry = registry;
    for (auto& entry : flat_registry) entry.second.height = 1e-6;
    table_plane.set_registry(flat_registry);
    hal::camera::Frame frame;
    frame.image = renderer.render(truth, options.seed * 1000003ULL + static_cast<std::uint64_t>(k));
    frame.sequence = static_cast<std::uint64_t>(k);

    // Interleaved: baseline then perception on the same frame, so both see the same machine load.
    {
      cv::Mat grey;
      std::vector<int> ids;
      std::vector<std::vector<cv::Point2f>> corners;
      const std::int64_t start = lockfree::monotonic_now_ns();
      cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
      cv::aruco::detectMarkers(grey, dictionary, corners, ids, default_parameters);
      baseline_latency_ms.push_back(static_cast<double>(lockfree::monotonic_now_ns() - start) *
                                    1e-6);
    }
    const std::int64_t start = lockfree::monotonic_now_ns();
    const std::int64_t start_cpu = lockfree::thread_cpu_now_ns();
    const hal::perception::ObservedScene observed = perception.observe(frame);
    cpu_ms.push_back(static_cast<double>(lockfree::thread_cpu_now_ns() - start_cpu) * 1e-6);
    latency_ms.push_back(static_cast<double>(lockfree::monotonic_now_ns() - start) * 1e-6);
    const hal::perception::ObservedScene flat = table_plane.observe(frame);

    frames_untrustworthy += observed.trustworthy() ? 0 : 1;
    objects_total += static_cast<int>(truth.objects.size());
    for (const auto& real : truth.objects) {
      for (const auto& seen : observed.scene.objects) {
        if (seen.id != real.id) continue;
        ++objects_detected;
        position_error_mm.push_back(std::hypot(seen.x - real.x, seen.y - real.y) * 1000.0);
        yaw_error_rad.push_back(std::abs(scene::wrap_angle(seen.yaw - real.yaw)));
      }
      for (const auto& seen : flat.scene.objects) {
        if (seen.id == real.id) {
          plane_position_error_mm.push_back(std::hypot(seen.x - real.x, seen.y - real.y) * 1000.0);
        }
      }
    }
  }

  const double p95_mm = percentile(position_error_mm, 0.95);
  const double yaw_p95 = percentile(yaw_error_rad, 0.95);
  const double latency_p95 = percentile(latency_ms, 0.95);
  std::printf(
      "bench_perception: %d scenes (seed %llu), %dx%d, noise sigma %.1f, blur %.1f px, "
      "one OpenCV thread\n",
      options.scenes, static_cast<unsigned long long>(options.seed), camera.intrinsics.width_px,
      camera.intrinsics.height_px, camera.effects.noise_sigma, camera.effects.blur_sigma_px);
  std::printf(
      "calibration from 10 empty-table frames: camera position error %.2f mm, RMS %.3f px\n",
      calibration_position_error_mm, calibration.rms_reprojection_px);
  std::printf("detected %d of %d objects (%.1f%%); %d of %d frames untrustworthy\n",
              objects_detected, objects_total,
              100.0 * objects_detected / std::max(objects_total, 1), frames_untrustworthy,
              options.scenes);
  std::printf("position error  p50 %.2f mm  p95 %.2f mm  max %.2f mm   (goal p95 <= 5 mm)\n",
              percentile(position_error_mm, 0.5), p95_mm, percentile(position_error_mm, 1.0));
  std::printf("yaw error       p50 %.4f rad p95 %.4f rad max %.4f rad (goal p95 <= 0.05 rad)\n",
              percentile(yaw_error_rad, 0.5), yaw_p95, percentile(yaw_error_rad, 1.0));
  std::printf("  same markers cast on the table plane: p50 %.2f mm  p95 %.2f mm\n",
              percentile(plane_position_error_mm, 0.5), percentile(plane_position_error_mm, 0.95));
  std::printf("latency observe p50 %.2f ms  p95 %.2f ms  (goal p95 <= 15 ms)\n",
              percentile(latency_ms, 0.5), latency_p95);
  std::printf(
      "  its thread CPU time p50 %.2f ms  p95 %.2f ms  (wall time above also waits for the core)\n",
      percentile(cpu_ms, 0.5), percentile(cpu_ms, 0.95));
  std::printf("  baseline detectMarkers, OpenCV defaults: p50 %.2f ms  p95 %.2f ms\n",
              percentile(baseline_latency_ms, 0.5), percentile(baseline_latency_ms, 0.95));
  if (!options.json.empty()) {
    std::ofstream out(options.json);
    out << "{\n"
        << "  \"scenes\": " << options.scenes << ",\n"
        << "  \"seed\": " << options.seed << ",\n"
        << "  \"objects_total\": " << objects_total << ",\n"
        << "  \"objects_detected\": " << objects_detected << ",\n"
        << "  \"frames_untrustworthy\": " << frames_untrustworthy << ",\n"
        << "  \"pose_error_p50_mm\": " << percentile(position_error_mm, 0.5) << ",\n"
        << "  \"pose_error_p95_mm\": " << p95_mm << ",\n"
        << "  \"yaw_error_p50_rad\": " << percentile(yaw_error_rad, 0.5) << ",\n"
        << "  \"yaw_error_p95_rad\": " << yaw_p95 << ",\n"
        << "  \"table_plane_pose_error_p95_mm\": " << percentile(plane_position_error_mm, 0.95)
        << ",\n"
        << "  \"latency_p50_ms\": " << percentile(latency_ms, 0.5) << ",\n"
        << "  \"latency_p95_ms\": " << latency_p95 << ",\n"
        << "  \"cpu_p50_ms\": " << percentile(cpu_ms, 0.5) << ",\n"
        << "  \"cpu_p95_ms\": " << percentile(cpu_ms, 0.95) << ",\n"
        << "  \"baseline_latency_p50_ms\": " << percentile(baseline_latency_ms, 0.5) << ",\n"
        << "  \"baseline_latency_p95_ms\": " << percentile(baseline_latency_ms, 0.95) << ",\n"
        << "  \"calibration_position_error_mm\": " << calibration_position_error_mm << "\n"
        << "}\n";
    if (!out) {
      std::fprintf(stderr, "bench_perception: cannot write %s\n", options.json.c_str());
      return 1;
    }
  }
  return 0;
}
