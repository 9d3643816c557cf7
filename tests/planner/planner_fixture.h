#pragma once
// Shared pieces of the planner tests: hand-made heuristics with known outputs and small tasks.

#include <condition_variable>
#include <memory>
#include <mutex>

#include "rhp/heuristic/scripted.h"
#include "rhp/sim/planner.h"
#include "rhp/sim/task_generator.h"

namespace rhp::sim::test {

/// Always proposes the same action and values every state `value`: roll-out rewards then depend
/// only on the task, so scores can be computed by hand.
class FixedHeuristic final : public Heuristic {
 public:
  FixedHeuristic(Action action, double value) : action_(action), value_(value) {}
  std::string name() const override { return "fixed"; }
  void evaluate(const std::vector<const SceneState*>& states, const ActionSpace& /*space*/,
                const std::vector<Rng*>& /*rngs*/, std::vector<HeuristicOutput>& out) override {
    out.resize(states.size());
    for (HeuristicOutput& o : out) {
      o.sample.action = action_;
      o.value = value_;
    }
  }
  std::unique_ptr<Heuristic> clone() const override {
    return std::make_unique<FixedHeuristic>(action_, value_);
  }

 private:
  Action action_;
  double value_;
};

/// Proposes a random turn (from the row's Rng) and values a state by the gripper's yaw: the
/// roll-outs differ, and the best one is the one that turned furthest counter-clockwise.
class RandomTurnHeuristic final : public Heuristic {
 public:
  std::string name() const override { return "random-turn"; }
  void evaluate(const std::vector<const SceneState*>& states, const ActionSpace& /*space*/,
                const std::vector<Rng*>& rngs, std::vector<HeuristicOutput>& out) override {
    out.resize(states.size());
    for (std::size_t i = 0; i < states.size(); ++i) {
      out[i].sample.action = Action{0.0, 0.0, rngs[i]->uniform(-0.5, 0.5), JawCommand::kKeep};
      out[i].value = states[i]->gripper.yaw;
    }
  }
  std::unique_ptr<Heuristic> clone() const override {
    return std::make_unique<RandomTurnHeuristic>();
  }
};

/// The scripted heuristic, but its first evaluate() blocks until the test opens the gate: lets a
/// test hold a search in progress.
class GatedHeuristic final : public Heuristic {
 public:
  struct Gate {
    std::mutex mutex;
    std::condition_variable cv;
    bool entered = false;
    bool open = false;
    void wait_entered() {
      std::unique_lock<std::mutex> lock(mutex);
      cv.wait(lock, [&] { return entered; });
    }
    void release() {
      std::lock_guard<std::mutex> lock(mutex);
      open = true;
      cv.notify_all();
    }
  };
  GatedHeuristic(const SimConfig& sim, std::shared_ptr<Gate> gate)
      : inner_(sim), sim_(sim), gate_(std::move(gate)) {}
  std::string name() const override { return "gated"; }
  void evaluate(const std::vector<const SceneState*>& states, const ActionSpace& space,
                const std::vector<Rng*>& rngs, std::vector<HeuristicOutput>& out) override {
    {
      std::unique_lock<std::mutex> lock(gate_->mutex);
      gate_->entered = true;
      gate_->cv.notify_all();
      gate_->cv.wait(lock, [&] { return gate_->open; });
    }
    inner_.evaluate(states, space, rngs, out);
  }
  std::unique_ptr<Heuristic> clone() const override {
    return std::make_unique<GatedHeuristic>(sim_, gate_);
  }

 private:
  heuristic::ScriptedHeuristic inner_;
  SimConfig sim_;
  std::shared_ptr<Gate> gate_;
};

inline Task generated_task(const SimConfig& sim, int index) {
  return TaskGenerator(sim.task, sim.world).generate(1, index);
}

/// Runs one search from the task's initial state.
inline const SearchResult& search_from_start(Planner& planner, const Task& task,
                                             const ActionSpace& space,
                                             const TerminationCondition& stop,
                                             std::uint64_t seed = 7, int actions_taken = 0) {
  static thread_local WorldSnapshot snapshot;
  World world(task, planner.sim_config().world);
  snapshot = world.snapshot();
  SearchRoot root;
  root.task = &task;
  root.snapshot = &snapshot;
  root.actions_taken = actions_taken;
  root.seed = seed;
  return planner.search(root, space, stop);
}

}  // namespace rhp::sim::test
