#pragma once
// The planner as the runtime sees it: a service that answers a decision request (a root scene
// and a deadline) with ranked candidate first actions and the scene predicted after each.
//
// rt never links the planner (sim, heuristic, libtorch): app wires sim's planner thread in behind
// this interface; tests use fakes. Types come from the scene vocabulary (rhp/scene).
//
// Contract:
//  - One caller thread (the executive) calls request() and poll(); neither blocks on a search.
//  - request() starts a decision for its root. A newer request supersedes an unanswered older
//    one: the source may drop the older decision, and the caller ignores decisions whose
//    request_id is not the one it waits for.
//  - The decision is due by `deadline_ns` (absolute, on the process's one clock,
//    rhp/lockfree/clock.h); an anytime source returns its best by then. A late decision is still
//    delivered, flagged.
//  - poll() delivers each final decision once.

#include <cstdint>
#include <vector>

#include "rhp/scene/action.h"
#include "rhp/scene/scene.h"

namespace rhp::rt {

struct DecisionRequest {
  std::uint64_t id = 0;    ///< chosen by the caller, increasing, echoed in the decision
  scene::SceneState root;  ///< the scene to plan from: observed, or predicted at an action's end
  int actions_taken = 0;   ///< actions of the task executed before the root (timeout rule)
  std::int64_t deadline_ns = 0;
  /// Ask-ahead only: the observed scene when the executing action began, and that action. A
  /// source that can simulate it re-roots on the observation (the scene after `executing` from
  /// `observed_start` in its model) instead of trusting the older prediction in `root`, so
  /// prediction errors do not add up over a task.
  bool has_observed_start = false;
  scene::SceneState observed_start;
  scene::ToolAction executing;
};

struct Candidate {
  scene::ToolAction action;  ///< the first action, in the tool frame at the root's start
  double score = 0.0;        ///< planner's score of the best roll-out starting with it
  bool has_prediction = false;
  scene::SceneState predicted;  ///< planner's scene after `action` (valid if has_prediction)
};

struct Decision {
  std::uint64_t request_id = 0;
  /// Best first; at most one entry per distinct first action. Empty: the source has no answer
  /// (the caller re-plans).
  std::vector<Candidate> ranked;
  bool deadline_missed = false;  ///< delivered after the request's deadline
};

class DecisionSource {
 public:
  virtual ~DecisionSource() = default;
  virtual void request(const DecisionRequest& request) = 0;
  /// True (and `out` filled) if a final decision arrived since the last call.
  [[nodiscard]] virtual bool poll(Decision& out) = 0;
};

/// The newest observed scene (perception, the virtual cell). One caller thread.
class SceneSource {
 public:
  virtual ~SceneSource() = default;
  /// True and `out` filled with the newest observation; false if none has arrived yet.
  [[nodiscard]] virtual bool latest(scene::SceneState& out) = 0;
};

}  // namespace rhp::rt
