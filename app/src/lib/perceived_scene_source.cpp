#include "rhp/app/perceived_scene_source.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "rhp/hal/camera/frame_socket.h"

namespace rhp::app {

namespace {

constexpr std::int64_t kFrameTimeoutNs = 200'000'000;          // one wait of the thread
constexpr std::int64_t kCalibrationTimeoutNs = 5'000'000'000;  // per frame at start

/// Distance (m) from a point to the nearest edge of a table of size sx x sy centred on 0
/// (negative outside).
double edge_distance(double x, double y, double sx, double sy) {
  return std::min(sx / 2.0 - std::abs(x), sy / 2.0 - std::abs(y));
}

}  // namespace

PerceivedCellSource::PerceivedCellSource(std::unique_ptr<CellSceneSource> cell,
                                         PerceivedSourceOptions options)
    : cell_(std::move(cell)), options_(std::move(options)) {
  if (options_.clock == nullptr) options_.clock = &lockfree::monotonic_clock();
  const hal::camera::CameraConfig& cc = options_.camera_config;
  try {
    switch (options_.camera) {
      case CameraKind::kVirtual: {
        CellSceneSource* world = cell_.get();
        const double sx = cc.table_markers.table_size_x_m;
        const double sy = cc.table_markers.table_size_y_m;
        camera_ = std::make_unique<hal::camera::VirtualCameraSource>(
            cc,
            [world, sx, sy] {
              scene::SceneState s;
              bool at_rest = false;
              if (!world->truth(s, at_rest)) {
                s = scene::SceneState{};  // the table is clear
                s.table_size_x = sx;
                s.table_size_y = sy;
              }
              return s;
            },
            *options_.clock, options_.seed);
        break;
      }
      case CameraKind::kSocket:
        camera_ = std::make_unique<hal::camera::SocketFrameSource>(options_.camera_socket);
        break;
      case CameraKind::kV4l2:
        camera_ = std::make_unique<hal::camera::V4l2FrameSource>(options_.camera_device, cc,
                                                                 *options_.clock);
        break;
    }
  } catch (const std::exception& e) {
    throw CellSceneSourceError(std::string("camera: ") + e.what());
  }
  stats_.camera = camera_->describe();

  if (!options_.calibration_file.empty()) {
    try {
      calibration_ = hal::perception::load_calibration(options_.calibration_file);
    } catch (const std::exception& e) {
      throw CellSceneSourceError("calibration " + options_.calibration_file + ": " + e.what());
    }
  } else {
    // The table is clear until the first lay-out: its corner markers alone are in view.
    std::vector<cv::Mat> frames;
    while (static_cast<int>(frames.size()) < options_.calibration_frames) {
      hal::camera::FrameResult r = camera_->next(kCalibrationTimeoutNs);
      if (r.status == hal::camera::FrameStatus::kTimeout) {
        throw CellSceneSourceError("calibration: no frame from " + camera_->describe() +
                                   " within 5 s (" + std::to_string(frames.size()) + " of " +
                                   std::to_string(options_.calibration_frames) + " taken)");
      }
      if (r.status != hal::camera::FrameStatus::kFrame) {
        throw CellSceneSourceError("calibration: " + camera_->describe() + " ended: " +
                                   (r.error.empty() ? std::string("end of stream") : r.error));
      }
      if (options_.on_frame) options_.on_frame(r.frame);
      frames.push_back(r.frame.image);
    }
    try {
      calibration_ =
          hal::perception::calibrate_from_frames(frames, cc.intrinsics, cc.table_markers);
    } catch (const std::exception& e) {
      throw CellSceneSourceError(std::string("calibration from the empty table: ") + e.what());
    }
  }
  stats_.calibration_rms_px = calibration_.rms_reprojection_px;
  try {
    perception_ = std::make_unique<hal::perception::MarkerPerception>(
        options_.perception, cc.table_markers, calibration_, hal::perception::ObjectRegistry{});
  } catch (const std::exception& e) {
    throw CellSceneSourceError(std::string("perception: ") + e.what());
  }
  thread_ = std::thread([this] { run(); });
}

PerceivedCellSource::~PerceivedCellSource() {
  stopping_.store(true);
  if (thread_.joinable()) thread_.join();
}

sim::Task PerceivedCellSource::prepare(int index, const RegionOverride& region) {
  sim::Task task = cell_->prepare(index, region);  // clears the table
  std::lock_guard<std::mutex> lock(mutex_);
  prepared_ = task;
  laid_out_ = false;
  have_scene_ = false;
  return task;
}

void PerceivedCellSource::lay_out() {
  cell_->lay_out();
  std::lock_guard<std::mutex> lock(mutex_);
  // Marker id = the object's index in the task, the identity the cell's scenes carry.
  registry_.clear();
  for (std::size_t i = 0; i < prepared_.objects.size(); ++i) {
    const sim::ObjectSpec& o = prepared_.objects[i];
    registry_[static_cast<int>(i)] = hal::perception::ObjectSpec{
        o.shape, o.size_x, o.size_y, o.height, static_cast<int>(i) == sim::Task::kTargetIndex};
  }
  registry_pending_ = true;
  laid_out_ = true;
  have_scene_ = false;
  last_accepted_.clear();
  ++layout_generation_;
  layout_ns_ = options_.clock->now_ns();
}

void PerceivedCellSource::clear() {
  cell_->clear();
  std::lock_guard<std::mutex> lock(mutex_);
  registry_.clear();
  registry_pending_ = true;
  laid_out_ = false;
  have_scene_ = false;
  last_accepted_.clear();
  ++layout_generation_;
}

bool PerceivedCellSource::latest(scene::SceneState& out) {
  scene::SceneState objects;
  FrameStamp frame;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!laid_out_ || !have_scene_ || stats_.holding) return false;
    objects = newest_;
    frame = newest_frame_;
  }
  // The tool, the region and the table from the cell (the arm's joints, the task); the objects
  // as the camera saw them.
  if (!cell_->latest(out)) return false;
  if (!scene::same_objects(out, objects)) return false;  // a lay-out in between
  out.objects = std::move(objects.objects);
  last_returned_ = frame;
  return true;
}

std::string PerceivedCellSource::describe() const {
  return "camera perception (" + stats_.camera + ") of the " + cell_->describe();
}

PerceptionStats PerceivedCellSource::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

bool PerceivedCellSource::judge(const hal::perception::ObservedScene& seen, scene::SceneState& out,
                                std::vector<std::string>& blocking,
                                std::vector<std::string>& blocking_keys) {
  const double sx = options_.camera_config.table_markers.table_size_x_m;
  const double sy = options_.camera_config.table_markers.table_size_y_m;
  out = scene::SceneState{};
  out.table_size_x = sx;
  out.table_size_y = sy;
  std::map<int, const scene::SceneObject*> accepted;
  for (const scene::SceneObject& o : seen.scene.objects) accepted[o.id] = &o;
  std::map<int, const hal::perception::PerceptionProblem*> off_table;
  for (const hal::perception::PerceptionProblem& p : seen.problems) {
    if (p.kind == hal::perception::ProblemKind::kOffTable) off_table[p.marker_id] = &p;
  }
  for (const hal::perception::PerceptionProblem& p : seen.problems) {
    if (!hal::perception::is_blocking(p.kind)) continue;
    if (p.kind == hal::perception::ProblemKind::kOffTable) continue;  // an observed drop
    if (p.kind == hal::perception::ProblemKind::kLostObject && registry_.count(p.marker_id)) {
      const auto last = last_accepted_.find(p.marker_id);
      if (last != last_accepted_.end() &&
          (last->second.dropped ||
           edge_distance(last->second.x, last->second.y, sx, sy) < kDropEdgeMarginM)) {
        continue;  // fell off the table out of view
      }
    }
    blocking.push_back(std::string(hal::perception::to_string(p.kind)) + ": " + p.detail);
    blocking_keys.push_back(std::string(hal::perception::to_string(p.kind)) + "/" +
                            std::to_string(p.marker_id));
  }
  for (const auto& [id, spec] : registry_) {
    scene::SceneObject o;
    o.id = id;
    o.shape = spec.shape;
    o.size_x = spec.size_x;
    o.size_y = spec.size_y;
    o.height = spec.height;
    o.is_target = spec.is_target;
    o.z = spec.height / 2.0;
    const auto seen_it = accepted.find(id);
    const auto last = last_accepted_.find(id);
    if (seen_it != accepted.end()) {
      o.x = seen_it->second->x;
      o.y = seen_it->second->y;
      o.yaw = seen_it->second->yaw;
    } else if (off_table.count(id) || last != last_accepted_.end()) {
      // Off the table (seen there, or lost at an edge): its last pose on the table, dropped.
      if (last != last_accepted_.end()) o = last->second;
      o.dropped = true;
    } else {
      continue;  // never seen: a blocking problem says so
    }
    out.objects.push_back(o);
  }
  for (const scene::SceneObject& o : out.objects) last_accepted_[o.id] = o;
  return blocking.empty() && out.objects.size() == registry_.size();
}

void PerceivedCellSource::run() {
  // The kinds and markers of the blocking problems reported last through on_hold: a hold is
  // reported again when they change, not when only their numbers do.
  std::vector<std::string> reported;
  while (!stopping_.load()) {
    hal::camera::FrameResult r = camera_->next(kFrameTimeoutNs);
    if (r.status == hal::camera::FrameStatus::kTimeout) continue;
    if (r.status != hal::camera::FrameStatus::kFrame) {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.failure = camera_->describe() + ": " +
                       (r.error.empty() ? std::string("the stream ended") : r.error);
      stats_.holding = true;
      stats_.problems = {"camera: " + stats_.failure};
      break;
    }
    std::uint64_t generation = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (registry_pending_) {
        perception_->set_registry(registry_);
        registry_pending_ = false;
      }
      generation = layout_generation_;
      // Nothing laid out, or a frame of the table before the lay-out: nothing to perceive.
      if (registry_.empty() || r.frame.capture_ns < layout_ns_) {
        if (options_.on_frame) options_.on_frame(r.frame);
        continue;
      }
    }
    const hal::perception::ObservedScene seen = perception_->observe(r.frame);
    const std::int64_t done_ns = options_.clock->now_ns();
    // Recorded after perception: encoding the frame must not delay the scene.
    if (options_.on_frame) options_.on_frame(r.frame);
    if (options_.on_perceived) options_.on_perceived(seen, done_ns);
    std::vector<std::string> blocking;
    std::vector<std::string> keys;
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (generation != layout_generation_) continue;  // perceived against an old lay-out
      scene::SceneState judged;
      const bool usable = judge(seen, judged, blocking, keys);
      ++stats_.frames;
      stats_.frames_dropped = r.frame.dropped;
      stats_.last_latency_ms = static_cast<double>(done_ns - r.frame.capture_ns) / 1e6;
      if (!usable) ++stats_.untrustworthy;
      if (usable) {
        newest_ = std::move(judged);
        newest_frame_ = {r.frame.sequence, r.frame.capture_ns, done_ns};
        have_scene_ = true;
      }
      stats_.holding = !usable;
      if (!usable && blocking.empty()) {
        blocking.push_back("objects missing from the view");
        keys.push_back("missing");
      }
      stats_.problems = blocking;
      changed = keys != reported;
    }
    if (changed) {
      reported = keys;
      if (options_.on_hold) options_.on_hold(blocking);
    }
  }
}

}  // namespace rhp::app
