#include "rhp/app/daemon.h"

#include <poll.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "rhp/app/agents.h"
#include "rhp/app/arm_session.h"
#include "rhp/app/control_socket.h"
#include "rhp/app/service_notifier.h"
#include "rhp/hal/arm/trajectory.h"
#include "rhp/sim/config.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/planner.h"
#include "rhp/sim/planner_thread.h"
#include "rhp/sim/renderer.h"
#include "rhp/sim/task_generator.h"

namespace rhp::app {

namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

const char* outcome_name(sim::Outcome o) {
  return sim::to_string(o);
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
  std::uint64_t planner_misses = 0;  ///< final result later than the request's deadline
  double last_decision_ms = 0.0;
  double decision_ms_total = 0.0;
  double moving_s = 0.0;  ///< arm executing actions, over all tasks
  double idle_s = 0.0;    ///< between actions while a task runs (planning not overlapped)
};

/// The cell thread's working set: built on that thread, used only there.
struct Daemon::Runner {
  sim::SimConfig sim;
  sim::ActionSpaceKind space = sim::ActionSpaceKind::kContinuous;
  std::unique_ptr<ArmSession> session;
  std::unique_ptr<sim::PlannerThread> planner;
  std::unique_ptr<sim::TaskGenerator> generator;
  std::uint64_t next_request_id = 1;
  int task_index = 0;
};

Daemon::Daemon(DaemonOptions options)
    : options_(std::move(options)), status_(std::make_unique<Status>()) {
  started_ns_ = steady_ns();
  settings_ = load_daemon_settings(options_.config_path);
  if (!options_.socket_path.empty()) settings_.daemon.socket_path = options_.socket_path;
  if (options_.task_seed)
    settings_.daemon.task_seed = static_cast<std::uint64_t>(*options_.task_seed);
  // Fail here, before any thread or bus exists, on a heuristic that cannot be built.
  sim::SimConfig sim;
  sim::apply_cell_gripper(sim, options_.config_path);
  table_size_x_ = sim.world.table_size_x;
  table_size_y_ = sim.world.table_size_y;
  (void)make_heuristic(settings_.planner.heuristic, sim,
                       sim::parse_action_space_kind(settings_.planner.action_space));
}

Daemon::~Daemon() {
  shutdown_.store(static_cast<int>(Shutdown::kQuick));
  cancel_waits_.store(true);
  if (cell_thread_.joinable()) cell_thread_.join();
}

void Daemon::log(DaemonLogLevel level, const std::string& line) {
  if (level < settings_.daemon.log_level) return;
  const std::string text = std::string("rhpd [") + to_string(level) + "] " + line;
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
               {"last_decision_ms", s.last_decision_ms},
               {"mean_decision_ms",
                s.decisions ? s.decision_ms_total / static_cast<double>(s.decisions) : 0.0},
               {"lead_ms", static_cast<double>(settings_.executive.executive.lead_ns) / 1e6},
               {"replan_budget_ms",
                static_cast<double>(settings_.executive.executive.replan_budget_ns) / 1e6}}},
             {"motion",
              {{"moving_s", s.moving_s},
               {"idle_s", s.idle_s},
               {"idle_fraction", s.moving_s > 0.0 ? s.idle_s / s.moving_s : 0.0}}}};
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
        if (!r["radius"].is_number() || r["radius"].get<double>() < 0.01 ||
            r["radius"].get<double>() > 0.2)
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
  if (command == "pause") {
    paused_.store(true);
    return {{"ok", true}, {"accepted", "pause"}};
  }
  if (command == "resume") {
    paused_.store(false);
    return {{"ok", true}, {"accepted", "resume"}};
  }
  return {{"ok", false},
          {"error", "unknown command '" + command + "' (status, start, stop, pause, resume)"}};
}

void Daemon::cell_main() {
  Runner r;
  auto set_state = [&](const std::string& state) {
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_->state = state;
  };
  auto publish = [&](const rt::ArmSnapshot& s) {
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
    r.sim = sim::SimConfig{};
    sim::apply_cell_gripper(r.sim, options_.config_path);
    r.space = sim::parse_action_space_kind(settings_.planner.action_space);
    r.generator = std::make_unique<sim::TaskGenerator>(r.sim.task, r.sim.world);
    sim::PlannerOptions planner_options;
    planner_options.rollouts = settings_.planner.rollouts;
    planner_options.horizon = settings_.planner.horizon;
    planner_options.threads = settings_.executive.planner.threads;
    // The cell thread and what it starts (the planner thread and its workers, the master's
    // service threads) run on planner.cpus, off the control thread's CPU; the control thread
    // pins itself to arm.rt.cpu.
    if (!settings_.executive.planner.cpus.empty()) {
      const rt::RtStepResult placed = rt::set_thread_cpus(settings_.executive.planner.cpus);
      if (!placed.ok) log(DaemonLogLevel::kWarn, "planner CPUs: " + placed.message);
    }
    r.planner = std::make_unique<sim::PlannerThread>(
        make_heuristic(settings_.planner.heuristic, r.sim, r.space), r.sim, r.space,
        planner_options);

    ArmSessionOptions so;
    so.config_path = options_.config_path;
    so.iface = options_.iface;
    so.rt = options_.rt;
    so.cancel = &cancel_waits_;
    so.allow_overload_on_loopback = true;
    so.on_snapshot = [&](const rt::ArmSnapshot& s) { publish(s); };
    so.log = [this](const std::string& line) { log(DaemonLogLevel::kInfo, line); };
    r.session = std::make_unique<ArmSession>(so);
    r.session->start();
    {
      std::lock_guard<std::mutex> lock(controller_mutex_);
      controller_ = &r.session->controller();
    }
    publish(r.session->snapshot(2.0));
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
      }
      (void)r.session->stop();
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
  ready_.store(true);
  log(DaemonLogLevel::kInfo, "ready: the arm's drives on " + r.session->can_config().interface);

  const hal::arm::ArmModel& model = r.session->arm_config().model;
  auto tool_pose = [&]() { return model.forward(r.session->snapshot().setpoint); };

  // One task, from the request to its outcome. Throws on arm errors (caught below).
  auto run_task = [&](const TaskRequest& request) {
    const int index = r.task_index++;
    sim::Task task = r.generator->generate(settings_.daemon.task_seed, index);
    if (request.region_x) {
      task.region_x = *request.region_x;
      task.region_y = *request.region_y;
    }
    if (request.region_radius) task.region_radius = *request.region_radius;
    const std::uint64_t episode_seed =
        sim::Rng::derive(settings_.daemon.task_seed, static_cast<std::uint64_t>(index)).next_u64();
    sim::Episode episode(task, r.sim, r.space, episode_seed);
    std::unique_ptr<sim::VideoRecorder> video;
    std::vector<cv::Mat> sheet;  // the same frames as one PNG, for a glance
    const sim::Renderer renderer;
    if (!options_.video_dir.empty()) {
      std::filesystem::create_directories(options_.video_dir);
      video = std::make_unique<sim::VideoRecorder>(
          options_.video_dir + "/task_" + std::to_string(index) + ".avi",
          renderer.config().pretty_size_px, 2.0);
      sheet.push_back(renderer.render_pretty(episode.world().scene_state(),
                                             "task " + std::to_string(index) + ": start"));
      video->add(sheet.back(), 2);
    }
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
    // The tool goes where the world's gripper went. The parallel jaw is symmetric under a half
    // turn, so the tool yaw may be the gripper's plus any multiple of pi: the smallest turn
    // first; if the arm refuses it (the wrist would leave its range on the way), the other way
    // round. Refused both ways: the MotionRefused of the first try propagates.
    auto submit_tool_to_gripper = [&](const sim::GripperState& g, scene::JawCommand jaw) {
      const hal::arm::PlanarPose from = tool_pose();
      const double turn = std::remainder(g.yaw - from.yaw, M_PI);  // in [-pi/2, pi/2]
      scene::CellAction a;
      // The simulated tool may end a few mm beyond its own workspace clip (the table plus its
      // margin, which equals the arm's rectangle); within kWorkspaceSlack the arm's edge serves.
      constexpr double kWorkspaceSlack = 0.01;  // m
      constexpr double kInside = 1e-4;          // m: the edge itself fails the arm's strict check
      const hal::arm::ArmGeometry& ws = model.geometry();
      auto into = [](double v, double lo, double hi) {
        return v < lo + kInside && v >= lo - kWorkspaceSlack   ? lo + kInside
               : v > hi - kInside && v <= hi + kWorkspaceSlack ? hi - kInside
                                                               : v;
      };
      a.target.x = into(g.x, ws.workspace_x_min, ws.workspace_x_max);
      a.target.y = into(g.y, ws.workspace_y_min, ws.workspace_y_max);
      a.jaw = jaw;
      std::exception_ptr first_refusal;
      for (const double candidate : {turn, turn - std::copysign(M_PI, turn)}) {
        a.target.yaw = from.yaw + candidate;
        try {
          return r.session->submit(a);
        } catch (const hal::arm::MotionRefused&) {
          if (!first_refusal) first_refusal = std::current_exception();
        }
      }
      std::rethrow_exception(first_refusal);
    };
    const double motion_timeout_s = settings_.daemon.safe_stop_timeout_s + 60.0;
    (void)submit_tool_to_gripper(episode.world().scene_state().gripper, scene::JawCommand::kOpen);
    r.session->wait_motion(motion_timeout_s);

    // Decisions. The first is planned from the observed scene with executive.replan_budget_ms.
    // Then ask-ahead: as soon as the arm starts an action, the next decision is requested for
    // the scene at its end, due executive.lead_ms before the motion ends (at least
    // min_budget_ms after asking), so planning overlaps the motion. In the simulated cell the
    // world has already executed the action when the arm starts it, so the scene at its end is
    // observed, not predicted; with a real scene source it is the planner's prediction (the
    // executive, rt/executive.h).
    const rt::ExecutiveConfig& timing = settings_.executive.executive;
    const lockfree::Clock& clock = lockfree::monotonic_clock();
    struct Pending {
      std::uint64_t id = 0;
      std::int64_t submitted_ns = 0;
      sim::GripperState gripper;  ///< the gripper of the scene planned from (for the video)
    };
    auto request_decision = [&](std::int64_t deadline_ns) {
      const sim::Observation& obs = episode.observe();
      sim::PlanRequest req;
      req.id = r.next_request_id++;
      req.task = *obs.model;
      req.snapshot = obs.exact_state != nullptr
                         ? *obs.exact_state
                         : sim::World::snapshot_of_scene(*obs.model, r.sim.world, obs.scene);
      req.actions_taken = episode.actions_taken();
      req.seed = sim::RhpAgent::decision_seed(episode_seed, episode.actions_taken());
      req.deadline_ns = deadline_ns;
      Pending p{req.id, clock.now_ns(), obs.scene.gripper};
      (void)r.planner->submit(req);
      return p;
    };
    // The final result of `pending`, or null if the planner gave none within 5 s of its
    // deadline (or a quick stop cancelled it).
    auto await_decision = [&](const Pending& pending,
                              std::int64_t deadline_ns) -> const sim::PlanResult* {
      const std::int64_t give_up_ns = deadline_ns + 5'000'000'000;
      bool cancelled = false;
      for (;;) {
        const sim::PlanResult* p = r.planner->poll();
        if (p != nullptr && p->request_id == pending.id && p->final) return p;
        const std::int64_t now = clock.now_ns();
        if (!cancelled && (shutdown() == Shutdown::kQuick || now > give_up_ns)) {
          r.planner->cancel();
          cancelled = true;
        }
        if (now > give_up_ns + 1'000'000'000) return nullptr;
        publish(r.session->snapshot());  // status stays current (waits <= one cycle)
      }
    };

    std::string end = "running";
    std::int64_t deadline_ns = clock.now_ns() + timing.replan_budget_ns;
    Pending pending = request_decision(deadline_ns);
    auto last_motion_end = std::chrono::steady_clock::now();
    while (!episode.done()) {
      if (shutdown() != Shutdown::kNone) {
        end = "stopped (rhpd stopping)";
        break;
      }
      if (stop_task_.exchange(false)) {
        end = "stopped";
        break;
      }
      if (paused_.load()) {  // the arm holds, the scene does not change: the pending decision stays
        set_state("paused");
        publish(r.session->snapshot());
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        last_motion_end = std::chrono::steady_clock::now();  // a pause is not idle time
        continue;
      }
      set_state("running");
      const sim::PlanResult* result = await_decision(pending, deadline_ns);
      if (result == nullptr) {
        end = "aborted: the planner gave no decision";
        break;
      }
      const double decision_ms =
          static_cast<double>(result->published_ns - pending.submitted_ns) / 1e6;
      {
        std::lock_guard<std::mutex> lock(status_mutex_);
        ++status_->decisions;
        if (result->deadline_missed) ++status_->planner_misses;
        status_->last_decision_ms = decision_ms;
        status_->decision_ms_total += decision_ms;
      }
      const sim::Action action = result->action;
      const sim::PlanResult decision = *result;  // the next poll() may replace *result
      const sim::GripperState gripper_before = pending.gripper;
      // Execute: the simulated cell's world, then the arm's tool to where its gripper went.
      const sim::StepResult step = episode.step(action);
      const hal::arm::Trajectory motion =
          submit_tool_to_gripper(episode.world().scene_state().gripper, step.executed.jaw);
      const auto motion_start = std::chrono::steady_clock::now();
      if (!episode.done()) {
        const std::int64_t now = clock.now_ns();
        const auto motion_ns = static_cast<std::int64_t>(motion.duration() * 1e9);
        deadline_ns = now + std::max(motion_ns - timing.lead_ns, timing.min_budget_ns);
        pending = request_decision(deadline_ns);
      }
      r.session->wait_motion(motion_timeout_s);
      const auto motion_end = std::chrono::steady_clock::now();
      {
        std::lock_guard<std::mutex> lock(status_mutex_);
        status_->moving_s += std::chrono::duration<double>(motion_end - motion_start).count();
        status_->idle_s += std::chrono::duration<double>(motion_start - last_motion_end).count();
        status_->current_task["actions"] = episode.actions_taken();
        status_->current_task["outcome"] = outcome_name(episode.outcome());
      }
      last_motion_end = motion_end;
      if (video) {
        sheet.push_back(decision_frame(
            renderer, episode.world().scene_state(), gripper_before, decision,
            "task " + std::to_string(index) + " action " + std::to_string(episode.actions_taken()) +
                "  " + sim::to_string(step.executed) + "  " + outcome_name(episode.outcome())));
        video->add(sheet.back());
      }
    }
    if (!episode.done()) r.planner->cancel();  // a stopped task leaves no search running
    if (video) {
      video->close();
      (void)sim::write_contact_sheet(options_.video_dir + "/task_" + std::to_string(index) + ".png",
                                     sheet, 6, 240);
    }
    if (episode.done()) end = outcome_name(episode.outcome());
    {
      std::lock_guard<std::mutex> lock(status_mutex_);
      switch (episode.outcome()) {
        case sim::Outcome::kSuccess:
          ++status_->tasks_succeeded;
          break;
        case sim::Outcome::kDropped:
          ++status_->tasks_dropped;
          break;
        case sim::Outcome::kTimeout:
          ++status_->tasks_timed_out;
          break;
        case sim::Outcome::kRunning:
          ++status_->tasks_aborted;
          break;
      }
      status_->current_task["outcome"] = end;
      status_->current_task["actions"] = episode.actions_taken();
      status_->last_task = status_->current_task;
      status_->current_task = nullptr;
      status_->state = "idle";
    }
    log(DaemonLogLevel::kInfo, "task " + std::to_string(index) + ": " + end + " after " +
                                   std::to_string(episode.actions_taken()) + " actions");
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
  }
  const rt::LoopStats& stats = r.session->stop();
  const auto us = [](std::int64_t ns) { return static_cast<double>(ns) / 1000.0; };
  write_summary({{"cycles", stats.cycles},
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
  r.planner.reset();
  cell_done_.store(true);
}

void Daemon::write_summary(const nlohmann::json& loop) {
  if (options_.summary_path.empty()) return;
  nlohmann::json summary = handle({{"command", "status"}});
  summary.erase("ok");
  summary["loop"] = loop;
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
    server->serve([this](const nlohmann::json& request) { return handle(request); });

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
