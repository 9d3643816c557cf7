#include "rhp/app/daemon.h"

#include <poll.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "rhp/app/agents.h"
#include "rhp/app/arm_session.h"
#include "rhp/app/cell_scene_source.h"
#include "rhp/app/control_socket.h"
#include "rhp/app/daemon_dds.h"
#include "rhp/app/daemon_recording.h"
#include "rhp/app/perceived_scene_source.h"
#include "rhp/app/planner_decision_source.h"
#include "rhp/app/service_notifier.h"
#include "rhp/app/stage_timing.h"
#include "rhp/hal/arm/trajectory.h"
#include "rhp/hal/dds/dds_config.h"
#include "rhp/rt/executive.h"
#include "rhp/sim/config.h"
#include "rhp/sim/planner.h"
#include "rhp/sim/planner_thread.h"
#include "rhp/sim/renderer.h"
#include "rhp/sim/scene_json.h"
#include "rhp/sim/task_generator.h"

namespace rhp::app {

namespace {

/// The command-line settings that override the cell file, as a session's manifest records them
/// (recording::SessionInfo::overrides: the file's dotted key, the value in its units).
std::map<std::string, std::string> overrides_of(const DaemonOptions& o) {
  auto text = [](double v) {
    std::ostringstream s;
    s << std::setprecision(17) << v;
    return s.str();
  };
  std::map<std::string, std::string> out;
  if (o.replan_budget_ms) out["executive.replan_budget_ms"] = text(*o.replan_budget_ms);
  if (o.lead_ms) out["executive.lead_ms"] = text(*o.lead_ms);
  if (o.ask_ahead_budget_ms) out["executive.ask_ahead_budget_ms"] = text(*o.ask_ahead_budget_ms);
  if (o.task_seed) out["daemon.task_seed"] = std::to_string(*o.task_seed);
  if (o.observation) out["daemon.observation"] = to_string(*o.observation);
  if (o.camera_source) out["daemon.camera_source"] = to_string(*o.camera_source);
  if (!o.camera_socket.empty()) out["daemon.camera_socket"] = o.camera_socket;
  if (!o.iface.empty()) out["can.interface"] = o.iface;
  return out;
}

/// The target region radii a `start` may ask for (m): the control socket's and DDS's.
constexpr double kMinRegionRadiusM = 0.01;
constexpr double kMaxRegionRadiusM = 0.2;

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// The cell after an action, with the decision's roll-outs: a line from where the gripper was
/// to where each roll-out predicted it, and a dot where it predicted the target; the chosen
/// (best) roll-out in green, the others in grey.
cv::Mat decision_frame(const sim::Renderer& renderer, const sim::SceneState& after,
                       const sim::GripperState& before, const sim::PlanResult& decision,
                       const std::string& caption) {
  cv::Mat frame = renderer.render_pretty(after, caption);
  const int size = frame.cols;
  const cv::Point2d from = renderer.to_pixel(before.x, before.y, size);
  for (int pass = 0; pass < 2; ++pass) {  // the best one last, on top
    for (const sim::RolloutSummary& r : decision.rollouts) {
      const bool best = r.index == decision.best_index;
      if (best != (pass == 1)) continue;
      const cv::Scalar colour = best ? cv::Scalar(40, 200, 40) : cv::Scalar(150, 150, 150);
      const cv::Point2d g = renderer.to_pixel(r.final_gripper_x, r.final_gripper_y, size);
      const cv::Point2d t = renderer.to_pixel(r.final_target_x, r.final_target_y, size);
      cv::line(frame, from, g, colour, best ? 2 : 1, cv::LINE_AA);
      cv::circle(frame, t, best ? 4 : 2, colour, cv::FILLED, cv::LINE_AA);
    }
  }
  return frame;
}

/// The task's objects as the cell lays them out (the perception registry: marker id = index),
/// for the task_start event: what a replay's perception needs.
nlohmann::json catalogue_json(const sim::Task& task) {
  nlohmann::json objects = nlohmann::json::array();
  for (std::size_t i = 0; i < task.objects.size(); ++i) {
    const sim::ObjectSpec& o = task.objects[i];
    objects.push_back({{"id", i},
                       {"shape", scene::to_string(o.shape)},
                       {"size_x", o.size_x},
                       {"size_y", o.size_y},
                       {"height", o.height},
                       {"mass_kg", o.mass_kg},
                       {"friction", o.friction},
                       {"target", static_cast<int>(i) == sim::Task::kTargetIndex}});
  }
  return objects;
}

/// True if `a` and `b` report the same poses (an unchanged observation is not recorded twice).
bool same_observation(const scene::SceneState& a, const scene::SceneState& b) {
  if (a.objects.size() != b.objects.size()) return false;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    const scene::SceneObject& p = a.objects[i];
    const scene::SceneObject& q = b.objects[i];
    if (p.id != q.id || p.x != q.x || p.y != q.y || p.z != q.z || p.yaw != q.yaw ||
        p.dropped != q.dropped)
      return false;
  }
  return a.gripper.x == b.gripper.x && a.gripper.y == b.gripper.y &&
         a.gripper.yaw == b.gripper.yaw && a.gripper.jaw_gap == b.gripper.jaw_gap &&
         a.gripper.grasped == b.gripper.grasped && a.region_x == b.region_x &&
         a.region_y == b.region_y;
}

/// The executive's scene source, handing each new observation it passes on (stamped when the
/// executive took it, on the session's clock) to `on_new` (the recording, DDS). Without one: a
/// pass-through.
/// When the executive took an observation and the camera frame behind it (stage_timing.h).
struct ObservationStamp {
  std::int64_t observed_ns = 0;
  std::optional<FrameStamp> frame;
};

class ObservedSceneTap final : public rt::SceneSource {
 public:
  using OnNew =
      std::function<void(std::int64_t, const scene::SceneState&, const std::optional<FrameStamp>&)>;
  ObservedSceneTap(CellSceneSource& inner, OnNew on_new, const lockfree::Clock& clock)
      : inner_(inner), on_new_(std::move(on_new)), clock_(clock) {}
  [[nodiscard]] bool latest(scene::SceneState& out) override {
    if (!inner_.latest(out)) return false;
    last_stamp_ = {clock_.now_ns(), inner_.last_returned_frame()};
    if (on_new_ && (!seen_any_ || !same_observation(out, last_))) {
      on_new_(last_stamp_.observed_ns, out, last_stamp_.frame);
      last_ = out;
      seen_any_ = true;
    }
    return true;
  }
  /// The observation latest() returned last (the executive's thread).
  [[nodiscard]] const ObservationStamp& last_stamp() const { return last_stamp_; }

 private:
  CellSceneSource& inner_;
  OnNew on_new_;
  const lockfree::Clock& clock_;
  scene::SceneState last_;
  bool seen_any_ = false;
  ObservationStamp last_stamp_;
};

/// The executive's decision source: the planner, with each request stamped as it is made
/// (when, and the observation the executive took just before: the one it planned from or
/// re-rooted on), for the stage timing of the action it leads to.
class StampingDecisionSource final : public rt::DecisionSource {
 public:
  struct Stamp {
    ObservationStamp observation;
    std::int64_t requested_ns = 0;
  };
  StampingDecisionSource(rt::DecisionSource& inner, const ObservedSceneTap& observations,
                         const lockfree::Clock& clock)
      : inner_(inner), observations_(observations), clock_(clock) {}
  void request(const rt::DecisionRequest& request) override {
    stamps_[request.id] = {observations_.last_stamp(), clock_.now_ns()};
    // Requests are answered in order; keep the last few (a held planner may be asked again).
    while (stamps_.size() > kKept) stamps_.erase(stamps_.begin());
    inner_.request(request);
  }
  [[nodiscard]] bool poll(rt::Decision& out) override { return inner_.poll(out); }
  [[nodiscard]] std::optional<Stamp> stamp_of(std::uint64_t request_id) const {
    const auto it = stamps_.find(request_id);
    if (it == stamps_.end()) return std::nullopt;
    return it->second;
  }

 private:
  static constexpr std::size_t kKept = 16;
  rt::DecisionSource& inner_;
  const ObservedSceneTap& observations_;
  const lockfree::Clock& clock_;
  std::map<std::uint64_t, Stamp> stamps_;
};

/// A delivered decision as the DecisionSample of the PlannerDecision topic.
hal::dds::DecisionSample decision_sample(const PlannerDecisionSource& planner,
                                         std::int64_t stamp_ns) {
  const sim::PlanResult& r = planner.last_delivered();
  hal::dds::DecisionSample d;
  d.stamp_ns = stamp_ns;
  d.request_id = r.request_id;
  d.action = r.action;
  d.score = r.score;
  d.rollouts = r.rollouts_completed;
  if (r.has_prediction) d.predicted.push_back(r.predicted);
  return d;
}

}  // namespace

/// What the cell thread publishes for `status` (guarded by status_mutex_).
struct Daemon::Status {
  std::string state = "starting";  ///< starting, idle, running, paused, stopping, failed
  std::string error;               ///< why the cell failed, if it did
  double ready_ms = -1.0;          ///< process start to ready
  // Arm.
  std::string master = "unconfigured";
  std::string fault;
  bool all_enabled = false;
  bool homed = false;
  std::uint64_t cycle = 0;
  std::vector<std::string> joint_states;
  // Tasks.
  int tasks_started = 0;
  int tasks_succeeded = 0;
  int tasks_dropped = 0;
  int tasks_timed_out = 0;
  int tasks_aborted = 0;        ///< stopped, refused motion, fault
  nlohmann::json current_task;  ///< null when idle
  nlohmann::json last_task;
  // Planner and motion.
  std::uint64_t decisions = 0;
  std::uint64_t planner_misses = 0;  ///< action boundaries with no trajectory ready (control side)
  std::uint64_t late_decisions = 0;  ///< decisions delivered after their deadline
  std::uint64_t fallbacks = 0;       ///< decisions executed with a candidate below the best
  double last_decision_ms = 0.0;
  double decision_ms_total = 0.0;
  std::uint64_t decisions_timed = 0;  ///< decisions behind decision_ms_total
  std::uint64_t rerooted = 0;         ///< ask-ahead requests re-rooted on an observation
  double moving_s = 0.0;              ///< arm executing actions, over all tasks
  double idle_s = 0.0;  ///< between actions while a task runs (planning not overlapped)
};

struct Daemon::CameraSetup {
  std::string camera_path;  ///< resolved daemon.camera_file
  hal::camera::CameraConfig camera;
  hal::perception::PerceptionConfig perception;
};

/// The cell thread's working set: built on that thread, used only there (the scene source's
/// world thread reads `measured` through its joint reader).
struct Daemon::Runner {
  sim::SimConfig sim;
  sim::ActionSpaceKind space = sim::ActionSpaceKind::kContinuous;
  std::unique_ptr<ArmSession> session;
  std::unique_ptr<PlannerDecisionSource> planner;
  std::unique_ptr<CellSceneSource> scenes;
  std::unique_ptr<ObservedSceneTap> observed_scenes;          ///< what the executive reads
  std::unique_ptr<StampingDecisionSource> stamped_decisions;  ///< what the executive asks
  StageHistograms stages;  ///< every executed action's stage durations, for the session
  std::unique_ptr<LiveLoopStats> loop_stats;  ///< the control thread's cycle observer
  std::unique_ptr<DaemonDds> dds;             ///< last: stops first (it calls handle())
  std::unique_ptr<rt::Executive> executive;
  int task_index = 0;
  std::mutex measured_mutex;
  bool measured_known = false;
  hal::arm::JointVector measured{};  ///< the master's measured joints, newest snapshot
};

Daemon::Daemon(DaemonOptions options)
    : options_(std::move(options)), status_(std::make_unique<Status>()) {
  started_ns_ = steady_ns();
  settings_ = load_daemon_settings(options_.config_path);
  if (!options_.socket_path.empty()) settings_.daemon.socket_path = options_.socket_path;
  if (options_.task_seed)
    settings_.daemon.task_seed = static_cast<std::uint64_t>(*options_.task_seed);
  if (options_.scene_source) settings_.daemon.scene_source = *options_.scene_source;
  if (!options_.virtual_cell_socket.empty())
    settings_.daemon.virtual_cell_socket = options_.virtual_cell_socket;
  if (!options_.sessions_dir.empty()) {
    settings_.daemon.sessions_dir = options_.sessions_dir;
    settings_.daemon.record = true;
  }
  if (options_.no_record) settings_.daemon.record = false;
  if (options_.no_dds) settings_.daemon.dds = false;
  if (options_.observation) settings_.daemon.observation = *options_.observation;
  if (options_.camera_source) settings_.daemon.camera_source = *options_.camera_source;
  if (!options_.camera_socket.empty()) settings_.daemon.camera_socket = options_.camera_socket;
  rt::ExecutiveConfig& timing = settings_.executive.executive;
  if (options_.replan_budget_ms) {
    // The cell file's ranges (rt/executive_config.h), and the minimum budget below it.
    const double min_ms = static_cast<double>(timing.min_budget_ns) / 1e6;
    if (!(*options_.replan_budget_ms >= std::max(1.0, min_ms) &&
          *options_.replan_budget_ms <= 60000.0))
      throw config::ConfigError("--replan-budget-ms " + std::to_string(*options_.replan_budget_ms) +
                                " is outside [" + std::to_string(std::max(1.0, min_ms)) +
                                ", 60000] (executive.min_budget_ms is the lower bound)");
    timing.replan_budget_ns = static_cast<std::int64_t>(*options_.replan_budget_ms * 1e6);
  }
  if (options_.lead_ms) {
    if (!(*options_.lead_ms >= 0.0 && *options_.lead_ms <= 10000.0))
      throw config::ConfigError("--lead-ms " + std::to_string(*options_.lead_ms) +
                                " is outside [0, 10000]");
    timing.lead_ns = static_cast<std::int64_t>(*options_.lead_ms * 1e6);
  }
  if (options_.ask_ahead_budget_ms) {
    const double min_ms = static_cast<double>(timing.min_budget_ns) / 1e6;
    const double v = *options_.ask_ahead_budget_ms;
    if (!rt::ask_ahead_budget_ms_allowed(v, min_ms))
      throw config::ConfigError("--ask-ahead-budget-ms " + std::to_string(v) +
                                " is neither 0 (until lead before the action ends) nor in [" +
                                std::to_string(min_ms) +
                                ", 60000] (executive.min_budget_ms is the lower bound)");
    timing.ask_ahead_budget_ns = static_cast<std::int64_t>(v * 1e6);
  }
  // Fail here, before any thread or bus exists, on a heuristic that cannot be built.
  sim::SimConfig sim;
  sim::apply_cell_gripper(sim, options_.config_path);
  table_size_x_ = sim.world.table_size_x;
  table_size_y_ = sim.world.table_size_y;
  (void)make_heuristic(settings_.planner.heuristic, sim,
                       sim::parse_action_space_kind(settings_.planner.action_space));
  if (settings_.daemon.observation == ObservationKind::kCamera) {
    // The camera file, relative to the cell file; its table must be the simulated cell's.
    auto setup = std::make_unique<CameraSetup>();
    std::filesystem::path camera_path(settings_.daemon.camera_file);
    if (camera_path.is_relative()) {
      // Beside the cell file, else the shipped configuration's (a derived cell file elsewhere
      // keeps the shipped camera).
      const std::filesystem::path beside =
          std::filesystem::path(options_.config_path).parent_path() / camera_path;
      camera_path = std::filesystem::exists(beside)
                        ? beside
                        : std::filesystem::path(config::default_config_dir()) / camera_path;
    }
    setup->camera_path = camera_path.string();
    setup->camera = hal::camera::load_camera_config(setup->camera_path);
    setup->perception = hal::perception::load_perception_config(setup->camera_path);
    const hal::camera::TableMarkerLayout& layout = setup->camera.table_markers;
    constexpr double kTableToleranceM = 1e-3;
    if (std::abs(layout.table_size_x_m - table_size_x_) > kTableToleranceM ||
        std::abs(layout.table_size_y_m - table_size_y_) > kTableToleranceM) {
      std::ostringstream why;
      why << setup->camera_path << ": the camera's table is " << layout.table_size_x_m << " x "
          << layout.table_size_y_m << " m, the cell's (" << options_.config_path << ") "
          << table_size_x_ << " x " << table_size_y_ << " m";
      throw config::ConfigError(why.str());
    }
    camera_setup_ = std::move(setup);
  }
}

Daemon::~Daemon() {
  shutdown_.store(static_cast<int>(Shutdown::kQuick));
  cancel_waits_.store(true);
  if (cell_thread_.joinable()) cell_thread_.join();
}

void Daemon::log(DaemonLogLevel level, const std::string& line) {
  if (level < settings_.daemon.log_level) return;
  const std::string text = std::string("rhpd [") + to_string(level) + "] " + line;
  if (level >= DaemonLogLevel::kWarn) {
    std::lock_guard<std::mutex> lock(recording_mutex_);
    if (DaemonRecording* rec = recording_live_.load()) rec->event(to_string(level), line);
  }
  std::lock_guard<std::mutex> lock(log_mutex_);
  if (options_.log) {
    options_.log(text);
  } else {
    std::cerr << text << "\n" << std::flush;
  }
}

nlohmann::json Daemon::handle(const nlohmann::json& request) {
  const std::string command = request.at("command").get<std::string>();
  if (command == "status") {
    nlohmann::json out;
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      const Status& s = *status_;
      out = {{"ok", true},
             {"state", s.state},
             {"error", s.error},
             {"pid", static_cast<long>(getpid())},
             {"ready_ms", s.ready_ms},
             {"arm",
              {{"master", s.master},
               {"fault", s.fault},
               {"all_enabled", s.all_enabled},
               {"homed", s.homed},
               {"cycle", s.cycle},
               {"joints", s.joint_states}}},
             {"tasks",
              {{"started", s.tasks_started},
               {"succeeded", s.tasks_succeeded},
               {"dropped", s.tasks_dropped},
               {"timed_out", s.tasks_timed_out},
               {"aborted", s.tasks_aborted},
               {"current", s.current_task},
               {"last", s.last_task}}},
             {"planner",
              {{"decisions", s.decisions},
               {"misses", s.planner_misses},
               {"late_decisions", s.late_decisions},
               {"fallbacks", s.fallbacks},
               {"last_decision_ms", s.last_decision_ms},
               {"mean_decision_ms",
                s.decisions_timed ? s.decision_ms_total / static_cast<double>(s.decisions_timed)
                                  : 0.0},
               {"rerooted", s.rerooted},
               {"lead_ms", static_cast<double>(settings_.executive.executive.lead_ns) / 1e6},
               {"replan_budget_ms",
                static_cast<double>(settings_.executive.executive.replan_budget_ns) / 1e6},
               {"ask_ahead_budget_ms",
                static_cast<double>(settings_.executive.executive.ask_ahead_budget_ns) / 1e6}}},
             {"motion",
              {{"moving_s", s.moving_s},
               {"idle_s", s.idle_s},
               {"idle_fraction", s.moving_s > 0.0 ? s.idle_s / s.moving_s : 0.0}}}};
    }
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      if (perceived_ != nullptr) {
        const PerceptionStats p = perceived_->stats();
        out["perception"] = {{"camera", p.camera},
                             {"frames", p.frames},
                             {"frames_dropped", p.frames_dropped},
                             {"untrustworthy", p.untrustworthy},
                             {"holding", p.holding},
                             {"problems", p.problems},
                             {"last_latency_ms", p.last_latency_ms},
                             {"calibration_rms_px", p.calibration_rms_px},
                             {"failure", p.failure}};
      } else {
        out["perception"] = nullptr;
      }
    }
    const ProcessMemory m = process_memory();
    out["process"] = {{"rss_kib", m.rss_kib}, {"locked_kib", m.locked_kib}};
    out["paused"] = paused_.load();
    return out;
  }
  if (command == "start") {
    if (!ready_.load()) return {{"ok", false}, {"error", "the cell is not ready yet"}};
    if (shutdown_.load() != 0) return {{"ok", false}, {"error", "rhpd is stopping"}};
    TaskRequest task;
    if (request.contains("target")) {
      if (!request["target"].is_number_integer())
        return {{"ok", false}, {"error", "\"target\" must be an integer object identity"}};
      task.target = request["target"].get<int>();
    }
    if (task.target != 0) {
      return {{"ok", false},
              {"error", "unknown target " + std::to_string(task.target) +
                            ": the simulated cell's target is object 0"}};
    }
    if (request.contains("region")) {
      const nlohmann::json& r = request["region"];
      if (!r.is_object() || !r.contains("x") || !r.contains("y") || !r["x"].is_number() ||
          !r["y"].is_number())
        return {{"ok", false},
                {"error", "\"region\" must be {\"x\": m, \"y\": m[, \"radius\": m]}"}};
      task.region_x = r["x"].get<double>();
      task.region_y = r["y"].get<double>();
      // The table of the simulation's world (centred at the origin of the cell frame).
      const double half_x = table_size_x_ / 2.0;
      const double half_y = table_size_y_ / 2.0;
      if (std::abs(*task.region_x) > half_x || std::abs(*task.region_y) > half_y)
        return {{"ok", false},
                {"error", "region centre (" + std::to_string(*task.region_x) + ", " +
                              std::to_string(*task.region_y) +
                              ") is off the table (|x| <= " + std::to_string(half_x) +
                              " m, |y| <= " + std::to_string(half_y) + " m)"}};
      if (r.contains("radius")) {
        if (!r["radius"].is_number() || r["radius"].get<double>() < kMinRegionRadiusM ||
            r["radius"].get<double>() > kMaxRegionRadiusM)
          return {{"ok", false}, {"error", "region radius must be a number in [0.01, 0.2] m"}};
        task.region_radius = r["radius"].get<double>();
      }
    }
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      if (!status_->current_task.is_null())
        return {{"ok", false}, {"error", "a task is running: stop it first"}};
    }
    std::lock_guard<std::mutex> lock(request_mutex_);
    if (pending_task_) return {{"ok", false}, {"error", "a task is already waiting to start"}};
    pending_task_ = task;
    stop_task_.store(false);
    paused_.store(false);
    return {{"ok", true}, {"accepted", "start"}};
  }
  if (command == "stop") {
    {
      std::lock_guard<std::mutex> lock(request_mutex_);
      pending_task_.reset();
    }
    stop_task_.store(true);
    paused_.store(false);
    return {{"ok", true}, {"accepted", "stop"}};
  }
  if (command == "inject") {
    // Fault injection for tests of the runtime (daemon.allow_fault_injection).
    if (!settings_.daemon.allow_fault_injection)
      return {{"ok", false},
              {"error", "fault injection is off (daemon.allow_fault_injection: false)"}};
    const std::string fault = request.value("fault", std::string());
    const double ms =
        request.contains("ms") && request["ms"].is_number() ? request["ms"].get<double>() : -1.0;
    // A held planner costs nothing but progress (0 releases a hold): up to 10 minutes, which a
    // test in a slow emulated guest may need. A stalled loop trips the arm: at most a minute.
    const double max_ms = fault == "hold-planner" ? 600'000.0 : 60'000.0;
    if (ms < 0.0 || ms > max_ms)
      return {{"ok", false},
              {"error", "inject: \"ms\" must be a number in [0, " +
                            std::to_string(static_cast<int>(max_ms)) + "] for " + fault}};
    const auto ns = static_cast<std::int64_t>(ms * 1e6);
    if (fault == "hold-planner") {
      std::lock_guard<std::mutex> lock(planner_mutex_);
      if (planner_ == nullptr) return {{"ok", false}, {"error", "the planner is not running"}};
      planner_->hold_decisions_until(lockfree::monotonic_clock().now_ns() + ns);
      log(DaemonLogLevel::kWarn, "fault injection: planner decisions held for " +
                                     std::to_string(static_cast<int>(ms)) + " ms");
      return {{"ok", true}, {"accepted", "inject"}};
    }
    if (fault == "stall-loop") {
      std::lock_guard<std::mutex> lock(controller_mutex_);
      if (loop_ == nullptr) return {{"ok", false}, {"error", "the control loop is not running"}};
      loop_->inject_stall(ns);
      log(DaemonLogLevel::kWarn, "fault injection: control loop stalled for " +
                                     std::to_string(static_cast<int>(ms)) + " ms");
      return {{"ok", true}, {"accepted", "inject"}};
    }
    return {{"ok", false},
            {"error", "inject: unknown fault '" + fault + "' (hold-planner, stall-loop)"}};
  }
  if (command == "pause") {
    paused_.store(true);
    return {{"ok", true}, {"accepted", "pause"}};
  }
  if (command == "resume") {
    paused_.store(false);
    return {{"ok", true}, {"accepted", "resume"}};
  }
  return {
      {"ok", false},
      {"error", "unknown command '" + command + "' (status, start, stop, pause, resume, inject)"}};
}

void Daemon::cell_main() {
  Runner r;
  auto set_state = [&](const std::string& state) {
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_->state = state;
  };
  auto publish = [&](const rt::ArmSnapshot& s) {
    if (r.dds) {
      r.dds->telemetry(lockfree::monotonic_clock().now_ns(), s);
      const bool faulted = s.master == hal::canopen::MasterState::kFaulted;
      r.dds->health("drives",
                    faulted ? hal::dds::HealthLevel::kError
                    : s.master == hal::canopen::MasterState::kOperational
                        ? hal::dds::HealthLevel::kOk
                        : hal::dds::HealthLevel::kWarn,
                    faulted ? std::string("faulted: ") + hal::canopen::to_string(s.fault.cause)
                            : std::string(hal::canopen::to_string(s.master)));
    }
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_->master = hal::canopen::to_string(s.master);
    status_->fault = s.master == hal::canopen::MasterState::kFaulted
                         ? std::string(hal::canopen::to_string(s.fault.cause)) + " (drive " +
                               std::to_string(s.fault.drive) + ")"
                         : "";
    status_->all_enabled = s.all_enabled;
    status_->cycle = s.cycle;
    status_->joint_states.clear();
    for (auto st : s.states) status_->joint_states.emplace_back(hal::canopen::to_string(st));
  };
  auto shutdown = [&] { return static_cast<Shutdown>(shutdown_.load()); };
  try {
    const PlannerServiceOptions po = cell_planner_options(settings_, options_.config_path);
    r.sim = po.sim;
    r.space = po.space;
    // The cell thread and what it starts (the planner thread and its workers, the master's
    // service threads, the scene source's world) run on planner.cpus, off the control thread's
    // CPU; the control thread pins itself to arm.rt.cpu.
    if (!settings_.executive.planner.cpus.empty()) {
      const rt::RtStepResult placed = rt::set_thread_cpus(settings_.executive.planner.cpus);
      if (!placed.ok) log(DaemonLogLevel::kWarn, "planner CPUs: " + placed.message);
    }
    r.planner = std::make_unique<PlannerDecisionSource>(
        make_heuristic(settings_.planner.heuristic, r.sim, r.space), po);

    if (settings_.daemon.record) {
      DaemonRecordingOptions ro;
      ro.sessions_dir = settings_.daemon.sessions_dir;
      ro.config_path = options_.config_path;
      ro.heuristic = settings_.planner.heuristic;
      ro.overrides = overrides_of(options_);
      recording_ = std::make_unique<DaemonRecording>(ro);
      {
        std::lock_guard<std::mutex> lock(recording_mutex_);
        recording_live_.store(recording_.get());
      }
      log(DaemonLogLevel::kInfo, "recording the session to " + recording_->directory());
    }
    ArmSessionOptions so;
    so.config_path = options_.config_path;
    if (recording_) so.can_log_path = recording_->can_log_path();
    so.iface = options_.iface;
    so.rt = options_.rt;
    so.cancel = &cancel_waits_;
    so.allow_overload_on_loopback = true;
    so.on_snapshot = [&](const rt::ArmSnapshot& s) {
      publish(s);
      std::lock_guard<std::mutex> lock(r.measured_mutex);
      r.measured = s.measured;
      r.measured_known = true;
    };
    so.log = [this](const std::string& line) { log(DaemonLogLevel::kInfo, line); };
    r.session = std::make_unique<ArmSession>(so);
    r.loop_stats =
        std::make_unique<LiveLoopStats>(recording_ ? &recording_->cycle_observer() : nullptr);
    r.session->controller().set_cycle_observer(r.loop_stats.get());
    if (settings_.daemon.dds) {
      const hal::dds::DdsSettings ds = hal::dds::load_dds_settings(options_.config_path);
      hal::dds::CommandLimits limits;  // what `start` accepts (handle() checks it again)
      limits.centre_limit_m = std::min(table_size_x_, table_size_y_) / 2.0;
      limits.min_radius_m = kMinRegionRadiusM;
      limits.max_radius_m = kMaxRegionRadiusM;
      r.dds = std::make_unique<DaemonDds>(
          ds, limits,
          [this](const nlohmann::json& request) {
            nlohmann::json reply = handle(request);
            std::lock_guard<std::mutex> lock(recording_mutex_);
            if (DaemonRecording* rec = recording_live_.load()) rec->command("dds", request, reply);
            return reply;
          },
          [this](DaemonLogLevel level, const std::string& line) { log(level, line); },
          r.loop_stats.get(),
          [this](hal::dds::TopicKind kind, std::int64_t /*stamp_ns*/, const std::string& cdr) {
            std::lock_guard<std::mutex> lock(recording_mutex_);
            if (DaemonRecording* rec = recording_live_.load()) rec->dds_sample(kind, cdr);
          });
      log(DaemonLogLevel::kInfo, "dds: cell '" + ds.cell_id + "' on domain " +
                                     std::to_string(ds.domain_id) + " (" +
                                     (ds.security ? "DDS Security" : "no security") + ")");
    }
    r.session->start();
    {
      std::lock_guard<std::mutex> lock(controller_mutex_);
      controller_ = &r.session->controller();
      loop_ = &r.session->loop();
    }
    publish(r.session->snapshot(2.0));
    if (settings_.daemon.scene_source == SceneSourceKind::kVirtualCell) {
      r.scenes = make_remote_cell_source(settings_.daemon.virtual_cell_socket);
    } else {
      r.scenes = make_local_cell_source(options_.config_path, settings_.daemon.task_seed,
                                        [&r](hal::arm::JointVector& q) {
                                          std::lock_guard<std::mutex> lock(r.measured_mutex);
                                          q = r.measured;
                                          return r.measured_known;
                                        });
    }
    if (camera_setup_) {
      PerceivedSourceOptions camera_options;
      camera_options.camera = settings_.daemon.camera_source;
      camera_options.camera_socket = settings_.daemon.camera_socket;
      camera_options.camera_device = settings_.daemon.camera_device;
      camera_options.camera_config = camera_setup_->camera;
      camera_options.perception = camera_setup_->perception;
      camera_options.calibration_file = settings_.daemon.calibration_file;
      camera_options.clock = &r.session->clock();
      camera_options.seed = settings_.daemon.task_seed + 1;
      camera_options.on_frame = [this](const hal::camera::Frame& frame) {
        std::lock_guard<std::mutex> lock(recording_mutex_);
        if (DaemonRecording* rec = recording_live_.load()) rec->camera_frame(frame);
      };
      camera_options.on_perceived = [this](const hal::perception::ObservedScene& seen,
                                           std::int64_t done_ns) {
        std::lock_guard<std::mutex> lock(recording_mutex_);
        if (DaemonRecording* rec = recording_live_.load()) rec->perception(seen, done_ns);
      };
      camera_options.on_hold = [this, &r](const std::vector<std::string>& problems) {
        std::string joined;
        for (const std::string& p : problems) joined += (joined.empty() ? "" : "; ") + p;
        if (problems.empty()) {
          log(DaemonLogLevel::kInfo, "perception: the scene is trustworthy again");
        } else {
          log(DaemonLogLevel::kWarn, "hold: the perceived scene is not trustworthy: " + joined);
        }
        {
          std::lock_guard<std::mutex> lock(recording_mutex_);
          if (DaemonRecording* rec = recording_live_.load())
            rec->event(problems.empty() ? "hold_end" : "hold",
                       problems.empty() ? "perception trustworthy" : joined,
                       {{"source", "perception"}, {"problems", problems}});
        }
        if (r.dds)
          r.dds->health(
              "perception",
              problems.empty() ? hal::dds::HealthLevel::kOk : hal::dds::HealthLevel::kWarn,
              problems.empty() ? std::string("trustworthy") : joined);
      };
      auto perceived =
          std::make_unique<PerceivedCellSource>(std::move(r.scenes), std::move(camera_options));
      {
        std::lock_guard<std::mutex> lock(status_mutex_);
        perceived_ = perceived.get();
      }
      log(DaemonLogLevel::kInfo, "perception: " + perceived->stats().camera + ", calibration rms " +
                                     std::to_string(perceived->stats().calibration_rms_px) + " px" +
                                     (settings_.daemon.calibration_file.empty()
                                          ? std::string(" (from the empty table)")
                                          : " (" + settings_.daemon.calibration_file + ")"));
      if (recording_) {
        // What a replay needs to perceive the recorded frames as rhpd did: the camera file
        // verbatim (the manifest holds only the cell file), and how perception was calibrated
        // (from the first `calibration_frames` recorded frames, or the file).
        std::ifstream camera_file(camera_setup_->camera_path, std::ios::binary);
        std::ostringstream camera_text;
        camera_text << camera_file.rdbuf();
        recording_->event("perception_start", "perception: " + perceived->stats().camera,
                          {{"camera_file", camera_setup_->camera_path},
                           {"camera_config", camera_text.str()},
                           {"calibration_file", settings_.daemon.calibration_file},
                           {"calibration_frames", PerceivedSourceOptions{}.calibration_frames},
                           {"calibration_rms_px", perceived->stats().calibration_rms_px}});
      }
      r.scenes = std::move(perceived);
    }
    r.observed_scenes = std::make_unique<ObservedSceneTap>(
        *r.scenes,
        (recording_ || r.dds)
            ? ObservedSceneTap::OnNew([this, &r](std::int64_t t, const scene::SceneState& sc,
                                                 const std::optional<FrameStamp>& frame) {
                if (recording_) recording_->scene(t, sc, frame);
                if (r.dds) r.dds->scene(t, sc);
              })
            : ObservedSceneTap::OnNew(),
        r.session->clock());
    r.stamped_decisions = std::make_unique<StampingDecisionSource>(*r.planner, *r.observed_scenes,
                                                                   r.session->clock());
    rt::ExecutiveConfig ec = settings_.executive.executive;
    ec.rules.max_actions = r.sim.reward.max_actions;
    ec.cpus.clear();  // step() runs on this thread, already placed
    r.executive = std::make_unique<rt::Executive>(
        ec, r.session->arm_config(), 1.0 / r.session->rate_hz(), *r.stamped_decisions,
        *r.observed_scenes, r.session->controller().motion(), r.session->clock());
    log(DaemonLogLevel::kInfo, "scenes from the " + r.scenes->describe());
  } catch (const std::exception& e) {
    log(DaemonLogLevel::kError, std::string("the cell did not come up: ") + e.what());
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      status_->state = "failed";
      status_->error = e.what();
    }
    if (r.session) {
      {
        std::lock_guard<std::mutex> lock(controller_mutex_);
        controller_ = nullptr;
        loop_ = nullptr;
      }
      (void)r.session->stop();
    }
    if (recording_) {
      {
        std::lock_guard<std::mutex> lock(recording_mutex_);
        recording_live_.store(nullptr);
      }
      recording_->stop();  // the session says how far the start came
    }
    cell_exit_.store(kExitStartFailed);
    cell_done_.store(true);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_->state = "idle";
    status_->ready_ms = static_cast<double>(steady_ns() - started_ns_) / 1e6;
  }
  {
    std::lock_guard<std::mutex> lock(planner_mutex_);
    planner_ = r.planner.get();
  }
  ready_.store(true);
  log(DaemonLogLevel::kInfo, "ready: the arm's drives on " + r.session->can_config().interface);

  const hal::arm::ArmModel& model = r.session->arm_config().model;
  const scene::TablePlacement& table = settings_.executive.table;
  auto tool_pose = [&]() { return model.forward(r.session->snapshot().setpoint); };

  // One task, from the request to its outcome. Throws on arm and scene-source errors (caught
  // below).
  auto run_task = [&](const TaskRequest& request) {
    const int index = r.task_index++;
    const sim::Task task =
        r.scenes->prepare(index, {request.region_x, request.region_y, request.region_radius});
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      ++status_->tasks_started;
      status_->state = "running";
      status_->current_task = {
          {"index", index},
          {"seed", settings_.daemon.task_seed},
          {"objects", task.objects.size()},
          {"region", {{"x", task.region_x}, {"y", task.region_y}, {"radius", task.region_radius}}},
          {"actions", 0},
          {"outcome", "running"}};
    }
    log(DaemonLogLevel::kInfo,
        "task " + std::to_string(index) + ": " + std::to_string(task.objects.size()) + " objects");
    if (recording_)
      recording_->event(
          "task_start", "task " + std::to_string(index),
          {{"index", index},
           {"objects", task.objects.size()},
           {"catalogue", catalogue_json(task)},
           {"region",
            {{"x", task.region_x}, {"y", task.region_y}, {"radius", task.region_radius}}}});

    // The drives: fault reset if needed, enable, home once, then the tool to the task's start.
    rt::ArmSnapshot s = r.session->snapshot();
    if (s.master == hal::canopen::MasterState::kFaulted) r.session->fault_reset();
    if (!r.session->snapshot().all_enabled) r.session->enable();
    bool homed = false;
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      homed = status_->homed;
    }
    if (!homed) {
      r.session->home(settings_.daemon.home_speed_fraction);
      std::lock_guard<std::mutex> lock(status_mutex_);
      status_->homed = true;
    }
    // The tool to the task's start pose with the jaw open. The parallel jaw is symmetric under
    // a half turn, so the tool yaw may be the start's plus any multiple of pi: the smallest
    // turn first; if the arm refuses it (the wrist would leave its range on the way), the other
    // way round. Refused both ways: the MotionRefused of the first try propagates.
    const double motion_timeout_s = settings_.daemon.safe_stop_timeout_s + 60.0;
    {
      const scene::PlanarPose start =
          table.to_cell({task.gripper_x, task.gripper_y, task.gripper_yaw});
      const hal::arm::PlanarPose from = tool_pose();
      const double turn = std::remainder(start.yaw - from.yaw, M_PI);  // in [-pi/2, pi/2]
      scene::CellAction a;
      a.target = start;
      a.jaw = scene::JawCommand::kOpen;
      std::exception_ptr first_refusal;
      bool moved = false;
      for (const double candidate : {turn, turn - std::copysign(M_PI, turn)}) {
        a.target.yaw = from.yaw + candidate;
        try {
          r.session->move(a, motion_timeout_s);
          moved = true;
          break;
        } catch (const hal::arm::MotionRefused&) {
          if (!first_refusal) first_refusal = std::current_exception();
        }
      }
      if (!moved) std::rethrow_exception(first_refusal);
    }
    r.scenes->lay_out();
    std::map<std::int32_t, sim::ObjectPrior> priors;  // the catalogue's masses and frictions
    for (std::size_t i = 0; i < task.objects.size(); ++i)
      priors[static_cast<std::int32_t>(i)] = {task.objects[i].mass_kg, task.objects[i].friction};
    r.planner->set_priors(std::move(priors));

    std::unique_ptr<sim::VideoRecorder> video;
    std::vector<cv::Mat> sheet;  // the same frames as one PNG, for a glance
    const sim::Renderer renderer;
    scene::SceneState truth;
    bool at_rest = false;
    if (!options_.video_dir.empty()) {
      std::filesystem::create_directories(options_.video_dir);
      video = std::make_unique<sim::VideoRecorder>(
          options_.video_dir + "/task_" + std::to_string(index) + ".avi",
          renderer.config().pretty_size_px, 2.0);
      if (r.scenes->truth(truth, at_rest)) {
        sheet.push_back(renderer.render_pretty(truth, "task " + std::to_string(index) + ": start"));
        video->add(sheet.back(), 2);
      }
    }

    // The executive runs the task (rt/executive.h): the first decision from the observed scene,
    // then ask-ahead while each action executes; it judges the observed scene when the arm
    // stops. This thread steps it every executive.poll_period_ms and keeps the books.
    const rt::ArmMotion& motion = r.session->controller().motion();
    const rt::ExecutiveStats before = r.executive->stats();
    Status books_before;  // the decision counters at the task's start (status shows them live)
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      books_before.decisions = status_->decisions;
      books_before.planner_misses = status_->planner_misses;
      books_before.late_decisions = status_->late_decisions;
      books_before.fallbacks = status_->fallbacks;
    }
    auto book_decisions = [&] {
      const rt::ExecutiveStats now_stats = r.executive->stats();
      std::lock_guard<std::mutex> lock(status_mutex_);
      status_->decisions = books_before.decisions + now_stats.decisions - before.decisions;
      status_->planner_misses =
          books_before.planner_misses + now_stats.planner_misses - before.planner_misses;
      status_->late_decisions =
          books_before.late_decisions + now_stats.late_decisions - before.late_decisions;
      status_->fallbacks = books_before.fallbacks + now_stats.fallbacks - before.fallbacks;
      const DecisionTiming& t = r.planner->timing();
      status_->last_decision_ms = t.last_ms;
      status_->decision_ms_total = t.total_ms;
      status_->decisions_timed = t.delivered;
      status_->rerooted = r.planner->rerooted();
    };
    std::uint64_t decisions_recorded = r.planner->timing().delivered;
    const std::uint64_t completed_base = motion.completed();
    const std::uint64_t started_base = motion.started();
    int actions_before = 0;  // executed before a pause
    int actions_done = 0;    // of this task
    bool executive_running = false;
    std::string end;  // why the task ended without a judgement (stopped, aborted)
    rt::TaskState judged = rt::TaskState::kIdle;  // the executive's end of the task, if it judged
    sim::PlanResult decision_at_start;
    scene::GripperState gripper_at_start;  // roll-outs of the decision the running action came from
    std::uint64_t last_started = 0;
    auto last_poll = std::chrono::steady_clock::now();
    auto begin = [&] {
      r.executive->start_task(r.session->snapshot().setpoint, actions_before);
      executive_running = true;
    };
    begin();
    const auto poll_period = std::chrono::nanoseconds(settings_.executive.executive.poll_period_ns);
    for (;;) {
      const auto now = std::chrono::steady_clock::now();
      const double dt = std::chrono::duration<double>(now - last_poll).count();
      last_poll = now;
      const std::uint64_t started = motion.started() - started_base;
      const std::uint64_t completed = motion.completed() - completed_base;
      {
        std::lock_guard<std::mutex> lock(status_mutex_);
        if (executive_running) {
          if (started > completed) {
            status_->moving_s += dt;
          } else if (started > 0) {
            status_->idle_s += dt;  // between actions: planning not overlapped
          }
        }
      }
      if (started != last_started) {
        last_started = started;
        // The action now starting came from the decision delivered last (stage_timing.h).
        const sim::PlanResult& d = r.planner->last_delivered();
        if (const auto stamp = r.stamped_decisions->stamp_of(d.request_id);
            stamp && r.planner->timing().delivered > 0) {
          StageStamps st;
          st.request_id = d.request_id;
          if (stamp->observation.frame) {
            st.frame = stamp->observation.frame->sequence;
            st.capture_ns = stamp->observation.frame->capture_ns;
            st.perceived_ns = stamp->observation.frame->perceived_ns;
          }
          st.observed_ns = stamp->observation.observed_ns;
          st.requested_ns = stamp->requested_ns;
          st.queue_ns = static_cast<std::int64_t>(d.queue_ms * 1e6);
          st.search_ns = static_cast<std::int64_t>(d.search_ms * 1e6);
          st.published_ns = d.published_ns;
          // Sample 0 (due at last_start_ns) is the held start; sample 1, a period later, is the
          // first setpoint that moves the arm.
          st.first_setpoint_ns = motion.last_start_ns() + motion.period_ns();
          st.action_end_ns = motion.last_end_ns();
          r.stages.add(st);
          if (recording_) recording_->stages(stage_json(st));
        }
        if (video) {
          decision_at_start = r.planner->last_delivered();
          if (r.scenes->truth(truth, at_rest)) gripper_at_start = truth.gripper;
        }
      }
      if (static_cast<int>(completed) > actions_done) {
        actions_done = static_cast<int>(completed);
        {
          std::lock_guard<std::mutex> lock(status_mutex_);
          status_->current_task["actions"] = actions_done;
        }
        if (video && r.scenes->truth(truth, at_rest)) {
          sheet.push_back(decision_frame(
              renderer, truth, gripper_at_start, decision_at_start,
              "task " + std::to_string(index) + " action " + std::to_string(actions_done)));
          video->add(sheet.back());
        }
      }
      const bool want_stop = shutdown() != Shutdown::kNone || stop_task_.load();
      if (executive_running && (want_stop || paused_.load())) r.executive->stop_task();
      if (executive_running) {
        r.executive->step();
        book_decisions();
        if (r.planner->timing().delivered != decisions_recorded) {
          decisions_recorded = r.planner->timing().delivered;
          if (recording_) recording_->decision(decision_record_json(*r.planner));
          if (r.dds) {
            r.dds->decision(decision_sample(*r.planner, r.session->clock().now_ns()));
            r.dds->health("planner", hal::dds::HealthLevel::kOk,
                          std::to_string(decisions_recorded) + " decisions");
          }
        }
        const rt::ExecutiveStats st = r.executive->stats();
        if (st.state != rt::TaskState::kRunning) {
          executive_running = false;
          if (st.state != rt::TaskState::kStopped) {
            judged = st.state;
            break;
          }
        }
      }
      if (!executive_running) {
        // Stopped or paused: wait for the arm to hold, then end or wait for resume.
        r.session->wait_motion(motion_timeout_s);
        r.planner->cancel();
        actions_before = static_cast<int>(motion.completed() - completed_base);
        if (shutdown() != Shutdown::kNone) {
          end = "stopped (rhpd stopping)";
          break;
        }
        if (stop_task_.exchange(false)) {
          end = "stopped";
          break;
        }
        if (paused_.load()) {
          set_state("paused");
          publish(r.session->snapshot());
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
          continue;
        }
        set_state("running");
        begin();  // resumed: a fresh decision from the observed scene
      }
      const rt::ArmSnapshot snap = r.session->snapshot();  // waits at most one control cycle
      publish(snap);
      if (snap.master == hal::canopen::MasterState::kFaulted) {
        // The master has quick-stopped every drive; the task cannot go on.
        r.executive->stop_task();
        r.executive->step();
        r.planner->cancel();
        r.scenes->clear();
        throw ArmSessionError(std::string("master faulted: ") +
                              hal::canopen::to_string(snap.fault.cause) + " (drive " +
                              std::to_string(snap.fault.drive) + ", code 0x" +
                              [&] {
                                char hex[16];
                                std::snprintf(hex, sizeof(hex), "%04x", snap.fault.code);
                                return std::string(hex);
                              }() +
                              ")");
      }
      std::this_thread::sleep_for(poll_period);
    }
    r.planner->cancel();  // an ended task leaves no search running
    r.session->wait_motion(motion_timeout_s);
    book_decisions();
    actions_done = static_cast<int>(motion.completed() - completed_base);
    // The outcome: the executive's judgement of the observed scene; where the source has the
    // executed world (virtual cells), the books count that world's judgement, as `rhp eval`
    // does (observation noise may see the target in the region when it is not).
    std::string outcome = end;
    std::string observed;
    if (judged != rt::TaskState::kIdle) {
      observed = rt::to_string(judged);
      const scene::JudgementRules rules{r.sim.world.drop_depth, r.sim.reward.max_actions};
      if (r.scenes->truth(truth, at_rest)) {
        outcome = scene::to_string(scene::judge_scene(truth, actions_done, rules));
        if (outcome == std::string("running")) outcome = "aborted: " + observed + " (observed)";
      } else {
        outcome = judged == rt::TaskState::kSucceeded  ? "success"
                  : judged == rt::TaskState::kDropped  ? "dropped"
                  : judged == rt::TaskState::kTimedOut ? "timeout"
                                                       : "aborted: " + observed;
      }
    }
    if (video) {
      video->close();
      (void)sim::write_contact_sheet(options_.video_dir + "/task_" + std::to_string(index) + ".png",
                                     sheet, 6, 240);
    }
    r.scenes->clear();
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      if (outcome == "success") {
        ++status_->tasks_succeeded;
      } else if (outcome == "dropped") {
        ++status_->tasks_dropped;
      } else if (outcome == "timeout") {
        ++status_->tasks_timed_out;
      } else {
        ++status_->tasks_aborted;
      }
      status_->current_task["outcome"] = outcome;
      status_->current_task["observed"] = observed;
      status_->current_task["actions"] = actions_done;
      status_->last_task = status_->current_task;
      status_->current_task = nullptr;
      status_->state = "idle";
    }
    log(DaemonLogLevel::kInfo, "task " + std::to_string(index) + ": " + outcome +
                                   (observed.empty() ? "" : " (executive: " + observed + ")") +
                                   " after " + std::to_string(actions_done) + " actions");
    if (recording_)
      recording_->event("task_end", "task " + std::to_string(index) + ": " + outcome,
                        {{"index", index},
                         {"outcome", outcome},
                         {"observed", observed},
                         {"actions", actions_done}});
  };

  while (shutdown() == Shutdown::kNone) {
    std::optional<TaskRequest> task;
    {
      std::lock_guard<std::mutex> lock(request_mutex_);
      task.swap(pending_task_);
    }
    try {
      if (!task) {
        publish(r.session->snapshot());
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      run_task(*task);
    } catch (const ArmSessionError& e) {
      // No snapshot within its timeout, a faulted master, a refused or cancelled wait: the task
      // (if any) ends; the health check of the main thread judges the loop itself.
      log(DaemonLogLevel::kError, std::string("cell: ") + e.what());
      std::lock_guard<std::mutex> lock(status_mutex_);
      if (!status_->current_task.is_null()) {
        ++status_->tasks_aborted;
        status_->current_task["outcome"] = std::string("aborted: ") + e.what();
        status_->last_task = status_->current_task;
        status_->current_task = nullptr;
      }
      status_->state = "idle";
    } catch (const std::exception& e) {
      log(DaemonLogLevel::kError, std::string("task aborted: ") + e.what());
      std::lock_guard<std::mutex> lock(status_mutex_);
      ++status_->tasks_aborted;
      status_->current_task["outcome"] = std::string("aborted: ") + e.what();
      status_->last_task = status_->current_task;
      status_->current_task = nullptr;
      status_->state = "idle";
    }
  }

  // Stopping. Safe: the drives are disabled from standstill. Quick: the loop's stop commands a
  // quick stop (ArmController::on_stop) with one last master cycle.
  set_state("stopping");
  if (shutdown() == Shutdown::kSafe) {
    try {
      const rt::ArmSnapshot s = r.session->snapshot();
      if (s.master != hal::canopen::MasterState::kFaulted && s.all_enabled) {
        r.session->disable(settings_.daemon.safe_stop_timeout_s);
      }
      log(DaemonLogLevel::kInfo, "safe stop: drives disabled");
    } catch (const std::exception& e) {
      log(DaemonLogLevel::kWarn, std::string("safe stop failed, quick stop instead: ") + e.what());
    }
  } else {
    log(DaemonLogLevel::kWarn, "quick stop");
  }
  {
    std::lock_guard<std::mutex> lock(controller_mutex_);
    controller_ = nullptr;  // the loop stops now: no liveness to watch
    loop_ = nullptr;
  }
  const rt::LoopStats& stats = r.session->stop();
  if (recording_) {
    recording_->stage_summary(r.stages.summary());
    {
      std::lock_guard<std::mutex> lock(recording_mutex_);
      recording_live_.store(nullptr);
    }
    recording_->stop();
    const recording::RecorderStatus rs = recording_->status();
    log(rs.ok ? DaemonLogLevel::kInfo : DaemonLogLevel::kError,
        "session " + recording_->directory() + (rs.ok ? " closed" : ": " + rs.error) + "; " +
            std::to_string(recording_->records_dropped()) + " records dropped");
  }
  const auto us = [](std::int64_t ns) { return static_cast<double>(ns) / 1000.0; };
  write_summary(r.stages.summary(), {{"cycles", stats.cycles},
                                     {"overruns", stats.overruns},
                                     {"periods_skipped", stats.periods_skipped},
                                     {"period_us", us(stats.period_ns)},
                                     {"wake_p50_us", us(stats.wake_latency.quantile_ns(0.5))},
                                     {"wake_p99_us", us(stats.wake_latency.quantile_ns(0.99))},
                                     {"wake_max_us", us(stats.wake_latency.max_ns())},
                                     {"compute_p99_us", us(stats.compute.quantile_ns(0.99))},
                                     {"rt", stats.rt_report.summary()}});
  std::ostringstream line;
  line << "control loop: " << stats.cycles << " cycles, " << stats.overruns
       << " overruns, wake-up p99 "
       << static_cast<double>(stats.wake_latency.quantile_ns(0.99)) / 1000.0 << " us";
  log(DaemonLogLevel::kInfo, line.str());
  {
    std::lock_guard<std::mutex> lock(planner_mutex_);
    planner_ = nullptr;
  }
  r.executive.reset();
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    perceived_ = nullptr;
  }
  r.scenes.reset();
  r.planner.reset();
  cell_done_.store(true);
}

void Daemon::write_summary(const nlohmann::json& stages, const nlohmann::json& loop) {
  if (options_.summary_path.empty()) return;
  nlohmann::json summary = handle({{"command", "status"}});
  summary.erase("ok");
  summary["loop"] = loop;
  summary["stages"] = stages;
  const std::string part = options_.summary_path + ".part";
  {
    std::ofstream out(part);
    out << summary.dump(2) << "\n";
    if (!out) return;
  }
  std::filesystem::rename(part, options_.summary_path);
}

int Daemon::run(int signal_fd) {
  ServiceNotifier notifier;
  std::unique_ptr<ControlServer> server;
  try {
    server = std::make_unique<ControlServer>(settings_.daemon.socket_path);
  } catch (const std::exception& e) {
    log(DaemonLogLevel::kError, e.what());
    return kExitStartFailed;
  }
  log(DaemonLogLevel::kInfo, "command interface on " + server->path());
  cell_thread_ = std::thread([this] { cell_main(); });

  int exit_code = kExitOk;
  int signals_seen = 0;
  bool announced_ready = false;
  const auto keep_alive_period = notifier.watchdog_timeout() / 2;
  auto next_keep_alive = std::chrono::steady_clock::now();
  bool healthy = true;
  std::uint64_t last_cycles = 0;
  std::int64_t last_progress_ns = steady_ns();
  while (!cell_done_.load()) {
    std::vector<pollfd> fds;
    if (signal_fd >= 0) fds.push_back({signal_fd, POLLIN, 0});
    for (int fd : server->poll_fds()) fds.push_back({fd, POLLIN, 0});
    (void)poll(fds.data(), fds.size(), 20);

    if (signal_fd >= 0 && (fds[0].revents & POLLIN) != 0) {
      signalfd_siginfo info{};
      if (read(signal_fd, &info, sizeof(info)) == static_cast<ssize_t>(sizeof(info))) {
        ++signals_seen;
        if (signals_seen == 1) {
          log(DaemonLogLevel::kInfo,
              std::string("signal ") + strsignal(static_cast<int>(info.ssi_signo)) + ": safe stop");
          notifier.stopping("safe stop");
          shutdown_.store(static_cast<int>(Shutdown::kSafe));
        } else {
          log(DaemonLogLevel::kWarn, "second signal: quick stop");
          shutdown_.store(static_cast<int>(Shutdown::kQuick));
          cancel_waits_.store(true);
        }
      }
    }
    server->serve([this](const nlohmann::json& request) {
      nlohmann::json reply = handle(request);
      if (request.value("command", std::string()) != "status") {
        std::lock_guard<std::mutex> lock(recording_mutex_);
        if (DaemonRecording* rec = recording_live_.load()) rec->command("socket", request, reply);
      }
      return reply;
    });

    if (!announced_ready && ready_.load()) {
      announced_ready = true;
      notifier.ready("ready");
    }
    // Health: the control loop's cycle count must advance (read wait-free from the RT side).
    bool watched = false;
    std::uint64_t cycles = 0;
    {
      std::lock_guard<std::mutex> lock(controller_mutex_);
      if (controller_ != nullptr) {
        watched = true;
        cycles = controller_->cycles_completed();
      }
    }
    const std::int64_t now_ns = steady_ns();
    if (!watched || cycles != last_cycles) {
      last_cycles = cycles;
      last_progress_ns = now_ns;
    } else if (healthy) {
      const double age_ms = static_cast<double>(now_ns - last_progress_ns) / 1e6;
      if (age_ms > settings_.daemon.loop_stall_ms) {
        healthy = false;
        exit_code = kExitStalled;
        log(DaemonLogLevel::kError, "control loop stalled: no new cycle for " +
                                        std::to_string(static_cast<int>(age_ms)) +
                                        " ms; quick stop");
        notifier.status("control loop stalled");
        shutdown_.store(static_cast<int>(Shutdown::kQuick));
        cancel_waits_.store(true);
      }
    }
    if (healthy && notifier.watchdog_enabled() &&
        std::chrono::steady_clock::now() >= next_keep_alive) {
      notifier.keep_alive();
      next_keep_alive = std::chrono::steady_clock::now() + keep_alive_period;
    }
  }
  cell_thread_.join();
  if (cell_exit_.load() != kExitOk && exit_code == kExitOk) exit_code = cell_exit_.load();
  log(DaemonLogLevel::kInfo, "exit " + std::to_string(exit_code));
  return exit_code;
}

ProcessMemory process_memory() {
  ProcessMemory m;
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      in >> m.rss_kib;
    } else if (key == "VmLck:") {
      in >> m.locked_kib;
    }
    std::string rest;
    std::getline(in, rest);
  }
  return m;
}

}  // namespace rhp::app
