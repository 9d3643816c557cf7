#pragma once
// Tasks through the whole runtime, as on the robot: `rhp virtual-cell` (the arm's CiA 402 drives
// on a loopback CAN bus, the table world following them, perturbed from the planner's model, and
// its camera) and `rhpd` on a cell file, which sees the objects through the camera (or the cell's
// own observer) and solves tasks one after another until stopped with SIGTERM. The demo and the
// latency-budget tuning run their tasks this way.
//
// Files in `out_dir`: rhpd.log, virtual_cell.log, rhpd_summary.json (rhpd's final status with
// the loop statistics and the stage histograms), sessions/<run>/ (the recorded session) and,
// with `videos`, videos/task_<k>.avi.

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rhp::app {

struct ClosedLoopOptions {
  std::string out_dir;
  std::string cell;  ///< the cell file
  int tasks = 1;
  int seed = 7;                        ///< the virtual cell's task seed and rhpd's
  std::string observation = "camera";  ///< "camera" or "ground-truth"
  bool videos = false;
  /// Further rhpd arguments (e.g. --replan-budget-ms 150 --lead-ms 100).
  std::vector<std::string> rhpd_args;
  /// Called about every 250 ms while a task runs: (task index, its actions so far, rhpd status).
  std::function<void(int, int, const nlohmann::json&)> progress;
  std::string label = "closed loop";  ///< names the run in errors
};

struct ClosedLoopResult {
  nlohmann::json summary;             ///< rhpd_summary.json
  std::vector<nlohmann::json> tasks;  ///< each task's `last` status entry (outcome, actions)
  double ready_ms = -1.0;
  int rhpd_exit = 0;
  double wall_s = 0.0;
};

/// Runs the tasks. Throws std::runtime_error naming the log to read if a process does not come
/// up, exits early or rhpd refuses a start.
[[nodiscard]] ClosedLoopResult run_closed_loop(const ClosedLoopOptions& options);

}  // namespace rhp::app
