#pragma once
// The `executive:` and `planner:` sections of the cell description (config/cell.yaml), parsed
// into plain structs and validated at load:
//
//   executive:
//     lead_ms: 100            # [0, 10000]  ask-ahead: a decision is due this long before the
//                             #             executing action ends
//     replan_budget_ms: 300   # [1, 60000]  a decision from the actual scene is due this long
//                             #             after its request
//     ask_ahead_budget_ms: 0  # 0 or [min_budget_ms, 60000]  an ask-ahead decision is due at most
//                             #             this long after its request (0: lead before the end)
//     min_budget_ms: 20       # [1, 10000]  no decision is due sooner; <= replan_budget_ms
//     poll_period_ms: 2       # [0.1, 100]  executive thread's period
//     max_candidates: 8       # [1, 256]    ranked first actions checked against the arm
//     table_in_cell: {x_m: 0, y_m: 0, yaw_rad: 0}   # the table's pose in the arm's frame
//   planner:
//     threads: 1              # [1, 16]     RHP workers, the planner thread included
//     torch_threads: 1        # [1, 16]     intra-op threads of a learned heuristic
//     cpus: [0]               # CPU set of the planner thread, its workers, the heuristic's
//                             # threads and the executive; distinct CPUs in [0, 1023], never
//                             # `arm.rt.cpu` (the control thread's)
//
// Every value is range-checked, unknown keys are refused, and cross-key rules throw
// config::ConfigError naming the keys and values (config/reader.h). The judgement rules
// (drop depth, action limit) are the simulation's (config/sim.yaml) and set by the wiring.

#include <string>
#include <vector>

#include "rhp/config/reader.h"
#include "rhp/rt/executive.h"
#include "rhp/scene/frames.h"

namespace rhp::rt {

struct PlannerPlacement {
  int threads = 1;
  int torch_threads = 1;
  std::vector<int> cpus;
};

struct ExecutiveSettings {
  ExecutiveConfig executive;  ///< executive.cpus is planner.cpus
  PlannerPlacement planner;
  /// Where the table (the frame of scenes and of the planner) lies in the cell (the arm's frame):
  /// for the scene source, which reports the arm's tool pose in the table frame. The executive
  /// itself needs none: it composes tool-frame actions with the arm's own cell-frame pose.
  scene::TablePlacement table;
};

/// executive.ask_ahead_budget_ms's range (also of rhpd's override): 0, no limit, or
/// [min_budget_ms, 60000].
[[nodiscard]] bool ask_ahead_budget_ms_allowed(double ms, double min_budget_ms) noexcept;

/// Parses the `executive:` and `planner:` sections of a cell file's root mapping, checking the
/// CPU set against `arm: rt: cpu`. Throws config::ConfigError.
[[nodiscard]] ExecutiveSettings read_executive_settings(const config::Reader& root);
/// Loads `path` and parses it with read_executive_settings.
[[nodiscard]] ExecutiveSettings load_executive_settings(const std::string& path);

}  // namespace rhp::rt
