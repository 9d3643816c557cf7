// `rhp replay SESSION`: plays a recorded rhpd session back through the same code
// (rhp/app/session_replay.h, README "Replaying a session").
//
//   rhp replay DIR [--rollouts N | --budget-ms B] [--heuristic FILE|scripted | --model FILE]
//                  [--json FILE] [--rate R | --as-fast-as-possible] [--start S] [--end S]
//                  [--loop] [--streams scene,decision,...,can] [--can-out IFACE [--map REC=OUT]]
//                  [--can-ids 0x181,0x700-0x77f] [--pause] [--frames all|acted] [--workers K]
//
// --pause starts paused and takes commands on standard input (rhp/app/playback_control.h): on
// a terminal the keys space (pause/resume), s (step one record) and q (quit), always available
// there; otherwise lines `pause`, `resume`, `toggle`, `step [N]`, `quit`.
//
// Every recorded decision is re-planned (the recorded root, priors, seed and completed roll-out
// set) and compared with the recorded choice; camera frames are perceived again and compared
// with the recorded perception; CAN frames are decoded as the master decodes them (and put back
// on a bus with --can-out); every stream is played on the virtual clock. Decisions are re-planned
// K at a time on their own planners (--workers; one per core), reported in recorded order. Exit
// codes: 0 the replay ran (also when decisions changed), 1 a session it cannot read (the error
// names the file and offset), 2 a bad option (named, with its value and the allowed range).
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/session_replay.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/recording/session_reader.h"

namespace {

using rhp::app::ReplayOptionError;
using rhp::recording::Stream;

/// The options as typed: parsed and range-checked here, so every bad value exits 2 with the
/// option, its value and the allowed range.
struct ReplayArguments {
  std::string directory;
  std::string rollouts;
  std::string budget_ms;
  std::string heuristic;
  std::string model;
  std::string json;
  std::string rate;
  bool as_fast_as_possible = false;
  std::string start;
  std::string end;
  bool loop = false;
  bool pause = false;
  std::string frames = "all";
  std::string streams;
  std::string can_out;
  std::string map;
  std::string can_ids;
  std::string workers;
};

double parse_number(const std::string& option, const std::string& text, double low, double high) {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno != 0 || !(value >= low) ||
      !(value <= high)) {
    std::ostringstream range;
    range << option << " " << text << ": expected a number in [" << low << ", " << high << "]";
    throw ReplayOptionError(range.str());
  }
  return value;
}

int parse_count(const std::string& option, const std::string& text, int low, int high) {
  const double value = parse_number(option, text, low, high);
  if (value != static_cast<double>(static_cast<int>(value)))
    throw ReplayOptionError(option + " " + text + ": expected a whole number in [" +
                            std::to_string(low) + ", " + std::to_string(high) + "]");
  return static_cast<int>(value);
}

nlohmann::json action_json(const rhp::sim::Action& a) {
  return {{"dx", a.dx}, {"dy", a.dy}, {"dyaw", a.dyaw}, {"jaw", rhp::sim::to_string(a.jaw)}};
}

std::atomic<bool> g_interrupted{false};
void on_interrupt(int /*signal*/) {
  g_interrupted.store(true);
}

int run_replay(const ReplayArguments& args) {
  // Every frame's decoded image and perception buffers are allocated and freed again: keep
  // them on the heap instead of mapping and unmapping each (page faults and zeroing measured
  // at twice the faults and 4x the system time of a heap that stays).
  (void)mallopt(M_MMAP_THRESHOLD, 64 << 20);
  (void)mallopt(M_TRIM_THRESHOLD, 256 << 20);
  // Handlers before anything slow: an interrupt during loading still ends with a report.
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  // Options first: a bad option is exit 2 whatever the session.
  rhp::app::ReplaySearchChange change;
  if (!args.rollouts.empty()) change.rollouts = parse_count("--rollouts", args.rollouts, 0, 4096);
  if (!args.budget_ms.empty())
    change.budget_ms = parse_number("--budget-ms", args.budget_ms, 0.001, 600000.0);
  change.heuristic = args.heuristic;
  // Decisions replayed at once: one planner each, as many as there are cores; one under a time
  // budget, whose searches would otherwise share the cores and do less work than asked.
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int workers = !args.workers.empty() ? parse_count("--workers", args.workers, 1, 64)
                      : change.budget_ms    ? 1
                                            : cores;
  change.model = args.model;
  rhp::app::PlaybackOptions playback;
  if (!args.rate.empty()) {
    if (args.as_fast_as_possible)
      throw ReplayOptionError("--rate and --as-fast-as-possible: choose one");
    playback.rate = parse_number("--rate", args.rate, 0.001, 1000.0);
  }
  if (!args.start.empty()) playback.start_s = parse_number("--start", args.start, 0.0, 1e9);
  if (!args.end.empty()) playback.end_s = parse_number("--end", args.end, 0.0, 1e9);
  if (playback.end_s <= playback.start_s)
    throw ReplayOptionError("--end " + args.end + ": must be after --start " +
                            std::to_string(playback.start_s));
  if (!args.streams.empty()) rhp::app::parse_stream_list(args.streams, playback);
  if (!args.can_ids.empty()) playback.can_ids = rhp::app::parse_can_ids(args.can_ids);
  const std::map<std::string, std::string> interface_map =
      args.map.empty() ? std::map<std::string, std::string>{}
                       : rhp::app::parse_interface_map(args.map);
  if (!args.map.empty() && args.can_out.empty())
    throw ReplayOptionError("--map " + args.map + ": needs --can-out (the buses to map onto)");
  // Frames go back on a bus with their recorded timing: real time unless told otherwise.
  if (!args.can_out.empty() && args.rate.empty() && !args.as_fast_as_possible) playback.rate = 1.0;

  std::unique_ptr<std::ofstream> json_out;
  if (!args.json.empty()) {
    json_out = std::make_unique<std::ofstream>(args.json);
    if (!*json_out) throw ReplayOptionError("--json " + args.json + ": cannot open for writing");
  }

  const rhp::recording::Manifest manifest = rhp::recording::read_manifest(args.directory);
  const bool replay_decisions = playback.plays(Stream::kDecision);
  std::unique_ptr<rhp::app::DecisionReplayPool> replayers;
  if (replay_decisions)
    replayers =
        std::make_unique<rhp::app::DecisionReplayPool>(args.directory, manifest, change, workers);
  const rhp::app::DecisionReplayer* replayer = replayers ? &replayers->replayer() : nullptr;

  auto playing = [&](Stream stream) { return playback.plays(stream); };
  std::unique_ptr<rhp::app::CanOutput> can_out;
  if (!args.can_out.empty())
    can_out = std::make_unique<rhp::app::CanOutput>(args.can_out, interface_map);
  rhp::app::CanopenReplay drives;
  std::unique_ptr<rhp::app::PerceptionReplayer> perception;
  std::string perception_off;
  if (playing(Stream::kCamera) && playing(Stream::kScene) && playing(Stream::kEvents)) {
    perception = std::make_unique<rhp::app::PerceptionReplayer>(args.directory, manifest);
    if (args.frames == "acted")
      perception->set_only_frames(rhp::app::acted_frames(args.directory, manifest));
  } else
    perception_off = "--streams leaves out camera, scene or events";

  // Pause and step: asked for, or a person at a terminal who may want them.
  std::unique_ptr<rhp::app::PlaybackControl> control;
  if (args.pause || isatty(STDIN_FILENO) == 1) {
    control = std::make_unique<rhp::app::PlaybackControl>();
    if (args.pause) {
      control->pause();
      std::cerr << "rhp.replay: paused ("
                << (isatty(STDIN_FILENO) == 1 ? "space resumes, s steps, q quits"
                                              : "commands: resume, step [N], pause, quit")
                << ")" << std::endl;
    }
    control->start_reading(STDIN_FILENO, [](const std::string& message) {
      std::cerr << "rhp.replay: " << message << std::endl;
    });
  }
  const auto wall_start = std::chrono::steady_clock::now();
  std::uint64_t decisions = 0;
  std::uint64_t identical = 0;
  std::uint64_t passes = 0;
  double session_s = 0.0;
  std::map<std::string, std::uint64_t> played;
  std::vector<std::string> torn;
  // One replayed decision against its record: a line on stdout and one in --json.
  auto report = [&](const rhp::app::DecisionVerdict& v) {
    ++decisions;
    if (v.identical) ++identical;
    const rhp::app::ActionDifference diff =
        rhp::app::action_difference(v.recorded_action, v.replayed_action);
    const double t_s = static_cast<double>(v.stamp_ns - manifest.start_runtime_ns) / 1e9;
    std::cout << "decision " << v.request_id << " at " << std::fixed << std::setprecision(3) << t_s
              << " s: ";
    if (v.identical) {
      std::cout << "identical (" << rhp::sim::to_string(v.replayed_action) << ", value "
                << std::setprecision(6) << v.replayed_value << ", " << v.replayed_rollouts
                << " roll-outs)\n";
    } else {
      std::cout << "changed: " << rhp::sim::to_string(v.recorded_action) << " -> "
                << rhp::sim::to_string(v.replayed_action) << " (moved " << std::setprecision(4)
                << diff.translation_m * 1000.0 << " mm, turned " << diff.yaw_rad << " rad"
                << (diff.jaw ? ", jaw differs" : "") << "), value " << std::setprecision(6)
                << v.recorded_value << " -> " << v.replayed_value << ", roll-outs "
                << v.recorded_rollouts << " -> " << v.replayed_rollouts << "\n";
    }
    std::cout.unsetf(std::ios::floatfield);
    if (json_out) {
      const nlohmann::json line = {
          {"request_id", v.request_id},
          {"t_s", t_s},
          {"identical", v.identical},
          {"recorded_action", action_json(v.recorded_action)},
          {"replayed_action", action_json(v.replayed_action)},
          {"recorded_value", v.recorded_value},
          {"replayed_value", v.replayed_value},
          {"value_difference", v.replayed_value - v.recorded_value},
          {"action_difference",
           {{"translation_m", diff.translation_m}, {"yaw_rad", diff.yaw_rad}, {"jaw", diff.jaw}}},
          {"recorded_rollouts", v.recorded_rollouts},
          {"replayed_rollouts", v.replayed_rollouts},
          {"replayed_fallback", v.replayed_fallback},
          // False when the search was changed, or the recording does not list what a
          // cut-short last wave kept (its summaries did not reach it).
          {"exact_work", v.exact_work},
          {"search_ms", v.search_ms}};
      *json_out << line.dump() << "\n";
    }
  };
  do {
    // One pass over the window on its own virtual clock (a ManualClock never goes back).
    rhp::lockfree::ManualClock clock(manifest.start_runtime_ns);
    rhp::app::SessionPlayback session(args.directory, manifest, playback, clock);
    session.set_control(control.get());
    rhp::app::PlaybackRecord r;
    while (!g_interrupted.load() && session.next(r)) {
      if (session.last_was_step()) {
        // Stepping: say what each step played.
        std::cerr << "rhp.replay: step: "
                  << (r.is_can ? std::string("can") : rhp::recording::to_string(r.stream))
                  << " record at " << std::fixed << std::setprecision(6)
                  << static_cast<double>(r.record.stamp_ns - manifest.start_runtime_ns) / 1e9
                  << " s" << std::defaultfloat << std::endl;
      }
      if (r.is_can) {
        ++played["can"];
        if (can_out) can_out->send(r.can);
        if (passes == 0) drives.frame(r.can, r.record.stamp_ns);
        continue;
      }
      ++played[rhp::recording::to_string(r.stream)];
      if (perception && passes == 0) perception->play(r);
      if (r.stream == Stream::kTelemetry && passes == 0) drives.telemetry(r.record.payload);
      if (r.stream != Stream::kDecision || !replayers ||
          r.record.type != rhp::recording::kDecisionType)
        continue;
      replayers->submit(rhp::app::parse_decision_record(r.record.payload, r.file, r.record.offset,
                                                        r.record.stamp_ns));
      // A step waits for its decision; otherwise report those finished so far.
      for (const rhp::app::DecisionVerdict& v : replayers->take(session.last_was_step())) report(v);
    }
    if (replayers)
      for (const rhp::app::DecisionVerdict& v : replayers->take(true)) report(v);
    ++passes;
    if (session.last_stamp_ns() > session.first_stamp_ns())
      session_s = static_cast<double>(session.last_stamp_ns() - session.first_stamp_ns()) / 1e9;
    if (passes == 1) torn = session.torn_tails();
    if (args.loop && !g_interrupted.load() && !(control && control->quit_requested()))
      std::cerr << "rhp.replay: pass " << passes << " done" << std::endl;
  } while (args.loop && !g_interrupted.load() && !(control && control->quit_requested()));
  if (control) control->stop_reading();
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  for (const std::string& t : torn) std::cerr << "rhp.replay: warning: " << t << "\n";
  std::cout << "replayed " << decisions << " decisions: " << identical << " identical, "
            << decisions - identical << " changed"
            << (replayer && replayer->search_changed() ? " (the search was changed)" : "")
            << "; heuristic " << (replayer ? replayer->heuristic_description() : "-") << "; "
            << session_s << " s recorded in " << wall_s << " s, " << passes
            << (passes == 1 ? " pass" : " passes") << "\n";
  // Camera frames through perception again (README: rhpd perceived the raw frame, the replay
  // perceives the recorded JPEG).
  rhp::app::PerceptionReplayTotals seen;
  if (perception) seen = perception->totals();
  if (!seen.enabled && perception_off.empty()) perception_off = seen.disabled_reason;
  const double p50_mm = rhp::app::percentile(seen.position_diff_mm, 50.0);
  const double p95_mm = rhp::app::percentile(seen.position_diff_mm, 95.0);
  const double p50_rad = rhp::app::percentile(seen.yaw_diff_rad, 50.0);
  const double p95_rad = rhp::app::percentile(seen.yaw_diff_rad, 95.0);
  if (seen.enabled) {
    std::cout << "perceived " << seen.frames << " recorded frames again (from their JPEG): pose "
              << "difference p50 " << p50_mm << " mm / " << p50_rad << " rad, p95 " << p95_mm
              << " mm / " << p95_rad << " rad; " << seen.trust_mismatches
              << " frames differ in trustworthiness, " << seen.object_mismatches
              << " objects accepted on one side only; calibration rms " << seen.calibration_rms_px
              << " px (rhpd " << seen.recorded_calibration_rms_px << " px)\n";
  } else {
    std::cout << "camera frames not perceived again: " << perception_off << "\n";
  }
  // The CAN frames through the master's decoding.
  nlohmann::json drive_json = nlohmann::json::array();
  for (const auto& [node, d] : drives.drives()) {
    std::cout << "drive " << node << ": " << d.tpdos << " TPDOs, " << d.heartbeats
              << " heartbeats (NMT " << d.nmt << "), " << d.emcys << " EMCY, "
              << d.transitions.size() << " CiA 402 states, last "
              << rhp::hal::canopen::to_string(d.state) << "\n";
    nlohmann::json transitions = nlohmann::json::array();
    for (const auto& [t, state] : d.transitions)
      transitions.push_back({{"t_s", static_cast<double>(t - manifest.start_runtime_ns) / 1e9},
                             {"state", rhp::hal::canopen::to_string(state)}});
    drive_json.push_back({{"node", node},
                          {"tpdos", d.tpdos},
                          {"heartbeats", d.heartbeats},
                          {"emcys", d.emcys},
                          {"nmt", d.nmt},
                          {"state", rhp::hal::canopen::to_string(d.state)},
                          {"states", transitions}});
  }
  if (drives.telemetry_compared() > 0)
    std::cout << "telemetry: all_enabled agrees with the decoded drive states in "
              << drives.telemetry_agreed() << " of " << drives.telemetry_compared()
              << " control cycles\n";
  if (can_out)
    std::cout << "CAN out: " << can_out->sent() << " frames sent, " << can_out->failed()
              << " not sent\n";
  if (json_out) {
    nlohmann::json streams = nlohmann::json::object();
    for (const auto& [name, count] : played) streams[name] = count;
    const nlohmann::json total = {
        {"total", true},
        {"decisions", decisions},
        {"identical", identical},
        {"changed", decisions - identical},
        {"search_changed", replayer && replayer->search_changed()},
        {"heuristic", replayer ? replayer->heuristic_description() : ""},
        {"session_s", session_s},
        {"wall_s", wall_s},
        {"passes", passes},
        {"records", streams},
        {"can_frames", drives.frames()},
        {"can_sent", can_out ? can_out->sent() : 0},
        {"can_not_sent", can_out ? can_out->failed() : 0},
        {"drives", drive_json},
        {"telemetry_compared", drives.telemetry_compared()},
        {"telemetry_all_enabled_agreed", drives.telemetry_agreed()},
        {"frames", seen.frames},
        {"frame_pose_diff_p50_mm", p50_mm},
        {"frame_pose_diff_p95_mm", p95_mm},
        {"frame_yaw_diff_p50_rad", p50_rad},
        {"frame_yaw_diff_p95_rad", p95_rad},
        {"trust_mismatches", seen.trust_mismatches},
        {"object_mismatches", seen.object_mismatches},
        {"calibration_rms_px", seen.calibration_rms_px},
        {"recorded_calibration_rms_px", seen.recorded_calibration_rms_px},
        {"perception", seen.enabled ? std::string("replayed") : perception_off},
        {"torn_tails", torn}};
    *json_out << total.dump() << "\n";
  }
  return 0;
}

void setup_replay(CLI::App& sub) {
  auto a = std::make_shared<ReplayArguments>();
  sub.add_option("session", a->directory, "session directory (rhpd's recording)");
  sub.add_option("--rollouts", a->rollouts,
                 "re-plan each decision with exactly N roll-outs instead of the recorded count "
                 "[0, 4096]");
  sub.add_option("--budget-ms", a->budget_ms,
                 "re-plan each decision as an anytime search of B ms (not reproducible)");
  sub.add_option("--heuristic", a->heuristic,
                 "scripted, or a model file whose hash must be the recorded one");
  sub.add_option("--model", a->model, "a model file used whatever its hash (explicit override)");
  sub.add_option("--json", a->json, "one JSON line per decision, then the total");
  sub.add_option("--rate", a->rate, "pace at R times real time (1: the recorded pace)");
  sub.add_flag("--as-fast-as-possible", a->as_fast_as_possible,
               "no pacing (the default): each record is handled before the next");
  sub.add_option("--start", a->start, "first second to play, from the session's start");
  sub.add_option("--end", a->end, "last second to play, from the session's start");
  sub.add_flag("--loop", a->loop, "play the window again and again until interrupted");
  sub.add_option("--frames", a->frames,
                 "camera frames to perceive again: all (default), or acted (only those the "
                 "daemon's executed actions were planned on)")
      ->check(CLI::IsMember({"all", "acted"}));
  sub.add_flag("--pause", a->pause,
               "start paused; standard input resumes, steps and quits (on a terminal: space, "
               "s, q; otherwise lines: resume, pause, toggle, step [N], quit)");
  sub.add_option("--streams", a->streams,
                 "streams to play: scene,decision,telemetry,command,events,camera,can (default "
                 "all)");
  sub.add_option("--can-out", a->can_out,
                 "put the recorded CAN frames back on this bus (loop:NAME, vcan0, can0) with "
                 "their recorded timing (--rate 1 unless --rate or --as-fast-as-possible)");
  sub.add_option("--map", a->map, "recorded interface onto output interface: vcan0=can0,...");
  sub.add_option("--workers", a->workers,
                 "decisions re-planned at once, each on its own planner (default: one per core); "
                 "the verdicts do not depend on it");
  sub.add_option("--can-ids", a->can_ids, "CAN identifiers to play: 0x181,0x700-0x77f");
  sub.callback([a] {
    try {
      if (a->directory.empty()) throw ReplayOptionError("a session directory is required");
      rhp::app::set_exit_code(run_replay(*a));
    } catch (const ReplayOptionError& e) {
      std::cerr << "rhp.replay: error: " << e.what() << "\n";
      rhp::app::set_exit_code(2);
    } catch (const std::exception& e) {
      std::cerr << "rhp.replay: error: " << e.what() << "\n";
      rhp::app::set_exit_code(1);
    }
  });
}

const bool kRegistered = rhp::app::register_command(
    {"replay", "Play a recorded session back: re-plan every decision and compare", &setup_replay});

}  // namespace
