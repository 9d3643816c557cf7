#include "rhp/heuristic/rrt.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "rhp/sim/episode.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::heuristic {
namespace {

using sim::SceneObject;
using sim::SceneState;

// Streams of one search, apart from each other.
constexpr std::uint64_t kSearchStream = 0x727274ULL;  // "rrt"

double wrap(double a) {
  return std::remainder(a, 2.0 * M_PI);
}

double footprint_radius(const SceneObject& o) {
  return o.shape == sim::ShapeKind::kCylinder ? o.size_x / 2.0
                                              : std::hypot(o.size_x, o.size_y) / 2.0;
}

bool off_table(double x, double y, const sim::WorldConfig& world, double margin) {
  return std::abs(x) > world.table_size_x / 2.0 - margin ||
         std::abs(y) > world.table_size_y / 2.0 - margin;
}

/// A point in the space the tree is spread over: the target centre and the tool pose.
struct Configuration {
  double target_x = 0.0;
  double target_y = 0.0;
  double tool_x = 0.0;
  double tool_y = 0.0;
  double tool_yaw = 0.0;
};

Configuration configuration_of(const SceneState& s) {
  return {s.target().x, s.target().y, s.gripper.x, s.gripper.y, s.gripper.yaw};
}

double weighted_distance(const Configuration& a, const Configuration& b, const RrtConfig& c) {
  return c.target_weight * std::hypot(a.target_x - b.target_x, a.target_y - b.target_y) +
         c.tool_weight * std::hypot(a.tool_x - b.tool_x, a.tool_y - b.tool_y) +
         c.yaw_weight_m_per_rad * std::abs(wrap(a.tool_yaw - b.tool_yaw));
}

/// True if something moved: the tool or an object by min_state_change_m or min_state_change_rad,
/// or the jaw state or grasp changed.
bool state_changed(const SceneState& before, const SceneState& after, const RrtConfig& c) {
  const sim::GripperState& g0 = before.gripper;
  const sim::GripperState& g1 = after.gripper;
  if (g0.jaw_closed != g1.jaw_closed || g0.grasped != g1.grasped) return true;
  if (std::hypot(g1.x - g0.x, g1.y - g0.y) >= c.min_state_change_m ||
      std::abs(wrap(g1.yaw - g0.yaw)) >= c.min_state_change_rad ||
      std::abs(g1.jaw_gap - g0.jaw_gap) >= c.min_state_change_m)
    return true;
  for (std::size_t k = 0; k < before.objects.size(); ++k) {
    const SceneObject& a = before.objects[k];
    const SceneObject& b = after.objects[k];
    if (std::hypot(b.x - a.x, b.y - a.y) >= c.min_state_change_m ||
        std::abs(wrap(b.yaw - a.yaw)) >= c.min_state_change_rad)
      return true;
  }
  return false;
}

struct Node {
  sim::WorldSnapshot snapshot;
  SceneState scene;
  int parent = -1;
  int depth = 0;
  sim::Action action;  ///< from the parent
  int primitive = -1;
  double progress = 0.0;  ///< scripted value estimate of `scene`
  int goal_expansions = 0;
};

/// A candidate action of an expansion.
struct Candidate {
  sim::Action action;
  int primitive = -1;
};

Candidate random_action(const sim::ActionSpace& space, sim::Rng& rng) {
  Candidate c;
  if (space.kind() == sim::ActionSpaceKind::kDiscrete) {
    c.primitive = rng.uniform_int(0, space.primitive_count() - 1);
    c.action = space.primitive(c.primitive);
    return c;
  }
  const sim::ContinuousVector lo = space.lower_bound();
  const sim::ContinuousVector hi = space.upper_bound();
  sim::ContinuousVector v{};
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = rng.uniform(lo[i], hi[i]);
  c.action = space.from_vector(v, nullptr);
  return c;
}

}  // namespace

sim::ContinuousVector action_vector(const sim::Action& a) {
  const double jaw =
      a.jaw == sim::JawCommand::kClose ? 1.0 : (a.jaw == sim::JawCommand::kOpen ? -1.0 : 0.0);
  return {a.dx, a.dy, a.dyaw, jaw};
}

void fill_returns_to_go(std::vector<DemoStep>& steps, double discount) {
  double running = 0.0;
  for (std::size_t k = steps.size(); k-- > 0;) {
    running = steps[k].reward + discount * running;
    steps[k].return_to_go = running;
  }
}

void validate(const RrtConfig& c) {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("rrt: " + what);
  };
  require(c.max_expansions >= 1, "max_expansions must be >= 1");
  require(c.time_limit_s > 0.0, "time_limit_s must be > 0");
  require(c.goal_bias >= 0.0 && c.goal_bias <= 1.0, "goal_bias must be in [0, 1]");
  require(c.goal_candidates >= 1 && c.random_candidates >= 1, "candidate counts must be >= 1");
  require(c.goal_revisit_penalty >= 0.0, "goal_revisit_penalty must be >= 0");
  require(c.target_weight >= 0.0 && c.tool_weight >= 0.0 && c.yaw_weight_m_per_rad >= 0.0,
          "distance weights must be >= 0");
  require(c.target_weight + c.tool_weight + c.yaw_weight_m_per_rad > 0.0,
          "at least one distance weight must be > 0");
  require(c.min_state_change_m >= 0.0 && c.min_state_change_rad >= 0.0,
          "min_state_change_m and min_state_change_rad must be >= 0");
  require(c.sample_edge_margin_m >= 0.0 && c.edge_check_margin_m >= 0.0,
          "edge margins must be >= 0");
}

RrtConfig load_rrt_config(const config::Reader& r) {
  r.reject_unknown_keys({"max_expansions", "time_limit_s", "goal_bias", "goal_candidates",
                         "random_candidates", "goal_revisit_penalty", "target_weight",
                         "tool_weight", "yaw_weight_m_per_rad", "min_state_change_m",
                         "min_state_change_rad", "sample_edge_margin_m", "edge_check_margin_m"});
  const RrtConfig d;
  RrtConfig c;
  c.max_expansions = r.integer("max_expansions", d.max_expansions, 1, 1000000);
  c.time_limit_s = r.number("time_limit_s", d.time_limit_s, 0.01, 86400.0);
  c.goal_bias = r.number("goal_bias", d.goal_bias, 0.0, 1.0);
  c.goal_candidates = r.integer("goal_candidates", d.goal_candidates, 1, 64);
  c.random_candidates = r.integer("random_candidates", d.random_candidates, 1, 64);
  c.goal_revisit_penalty = r.number("goal_revisit_penalty", d.goal_revisit_penalty, 0.0, 10.0);
  c.target_weight = r.number("target_weight", d.target_weight, 0.0, 100.0);
  c.tool_weight = r.number("tool_weight", d.tool_weight, 0.0, 100.0);
  c.yaw_weight_m_per_rad = r.number("yaw_weight_m_per_rad", d.yaw_weight_m_per_rad, 0.0, 10.0);
  c.min_state_change_m = r.number("min_state_change_m", d.min_state_change_m, 0.0, 0.1);
  c.min_state_change_rad = r.number("min_state_change_rad", d.min_state_change_rad, 0.0, 1.0);
  c.sample_edge_margin_m = r.number("sample_edge_margin_m", d.sample_edge_margin_m, 0.0, 0.25);
  c.edge_check_margin_m = r.number("edge_check_margin_m", d.edge_check_margin_m, 0.0, 0.1);
  try {
    validate(c);
  } catch (const std::invalid_argument& e) {
    throw r.error("max_expansions", e.what());
  }
  return c;
}

const char* precheck_action(const SceneState& s, const sim::Action& a,
                            const sim::WorldConfig& world, const RrtConfig& config) {
  const sim::GripperState& g = s.gripper;
  const bool moves = a.dx != 0.0 || a.dy != 0.0 || a.dyaw != 0.0;
  if (!moves) {
    if (a.jaw == sim::JawCommand::kKeep) return "does nothing";
    if (a.jaw == sim::JawCommand::kOpen && !g.jaw_closed) return "opens an open jaw";
    if (a.jaw == sim::JawCommand::kClose && g.jaw_closed) return "closes a closed jaw";
    return nullptr;
  }
  const double c = std::cos(g.yaw);
  const double sn = std::sin(g.yaw);
  const double move_x = c * a.dx - sn * a.dy;
  const double move_y = sn * a.dx + c * a.dy;
  const double x1 = g.x + move_x;
  const double y1 = g.y + move_y;
  if (std::abs(x1) > world.table_size_x / 2.0 + world.gripper.workspace_margin ||
      std::abs(y1) > world.table_size_y / 2.0 + world.gripper.workspace_margin)
    return "leaves the workspace";
  const double margin = config.edge_check_margin_m;
  if (g.grasped >= 0 && g.grasped < static_cast<int>(s.objects.size())) {
    // A held object turns with the tool about the tool's centre and moves with it.
    const SceneObject& held = s.objects[static_cast<std::size_t>(g.grasped)];
    const double rx = held.x - g.x;
    const double ry = held.y - g.y;
    const double cr = std::cos(a.dyaw);
    const double sr = std::sin(a.dyaw);
    if (off_table(x1 + cr * rx - sr * ry, y1 + sr * rx + cr * ry, world, margin))
      return "carries the held object off the table";
  }
  const double travel = std::hypot(move_x, move_y);
  if (travel <= 0.0) return nullptr;
  const double ux = move_x / travel;
  const double uy = move_y / travel;
  // The tool's footprint: the open jaw's outer extent, whatever its heading.
  const double tool_radius =
      std::hypot(s.jaw_open_gap / 2.0 + s.finger_width, s.finger_length / 2.0);
  for (std::size_t k = 0; k < s.objects.size(); ++k) {
    const SceneObject& o = s.objects[k];
    if (o.dropped || static_cast<int>(k) == g.grasped) continue;
    const double along = (o.x - g.x) * ux + (o.y - g.y) * uy;
    const double lateral = std::abs(-(o.x - g.x) * uy + (o.y - g.y) * ux);
    const double reach = tool_radius + footprint_radius(o);
    if (lateral >= reach || along < -reach || along > travel + reach) continue;
    // Pushed along the sweep for what is left of the travel once the tool touches it.
    const double contact = std::max(0.0, along - reach);
    const double pushed = std::max(0.0, travel - contact);
    if (off_table(o.x + ux * pushed, o.y + uy * pushed, world, margin))
      return "pushes an object off the table";
  }
  return nullptr;
}

RrtResult solve_rrt(const sim::Task& task, const sim::SimConfig& sim, sim::ActionSpaceKind kind,
                    const RrtConfig& config, std::uint64_t seed, const ScriptedConfig& scripted) {
  validate(config);
  const auto start = std::chrono::steady_clock::now();
  auto elapsed_s = [&start]() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const std::unique_ptr<sim::ActionSpace> space = sim::make_action_space(kind, sim.actions);
  ScriptedHeuristic guide(sim, scripted);
  sim::Rng rng = sim::Rng::derive(seed, kSearchStream);
  sim::World world(task, sim.world);
  const sim::WorldConfig& wc = sim.world;
  const sim::RewardConfig& reward = sim.reward;

  RrtResult result;
  RrtStats& stats = result.stats;
  std::vector<Node> nodes;
  nodes.reserve(static_cast<std::size_t>(config.max_expansions) + 1);
  {
    Node root;
    root.snapshot = world.snapshot();
    root.scene = world.scene_state();
    root.progress = guide.value(root.scene);
    nodes.push_back(std::move(root));
  }

  // Replays the actions from the root to `leaf` (then `last`) in a fresh World; fills the result
  // on success.
  auto accept = [&](int leaf, const Candidate& last) {
    std::vector<Candidate> path = {last};
    for (int n = leaf; n > 0; n = nodes[static_cast<std::size_t>(n)].parent)
      path.push_back({nodes[static_cast<std::size_t>(n)].action,
                      nodes[static_cast<std::size_t>(n)].primitive});
    std::reverse(path.begin(), path.end());
    sim::World replay(task, wc);
    std::vector<DemoStep> steps;
    sim::Outcome outcome = sim::Outcome::kRunning;
    for (const Candidate& c : path) {
      DemoStep step;
      step.state = replay.scene_state();
      step.action = c.action;
      step.primitive = c.primitive;
      step.vector = action_vector(c.action);
      (void)replay.execute(c.action);
      outcome = sim::judge(replay, static_cast<int>(steps.size()) + 1, reward);
      step.reward = sim::reward_for(outcome, reward);
      steps.push_back(std::move(step));
      if (outcome != sim::Outcome::kRunning) break;
    }
    if (outcome != sim::Outcome::kSuccess || steps.size() != path.size()) {
      ++stats.replays_failed;
      return false;
    }
    fill_returns_to_go(steps, reward.discount);
    result.solved = true;
    result.steps = std::move(steps);
    result.final_state = replay.scene_state();
    return true;
  };

  const double table_hx = wc.table_size_x / 2.0 - config.sample_edge_margin_m;
  const double table_hy = wc.table_size_y / 2.0 - config.sample_edge_margin_m;
  const double work_hx = wc.table_size_x / 2.0 + wc.gripper.workspace_margin;
  const double work_hy = wc.table_size_y / 2.0 + wc.gripper.workspace_margin;
  std::vector<Candidate> candidates;
  std::vector<sim::HeuristicOutput> outputs;
  std::vector<sim::Rng> policy_rngs;
  bool done = sim::judge(world, 0, reward) != sim::Outcome::kRunning;
  while (!done) {
    if (stats.expansions >= config.max_expansions) {
      stats.hit_expansion_limit = true;
      break;
    }
    if (elapsed_s() >= config.time_limit_s) {
      stats.hit_time_limit = true;
      break;
    }
    ++stats.iterations;
    const bool goal_directed = rng.uniform() < config.goal_bias;
    int chosen = -1;
    Configuration sample;
    candidates.clear();
    if (goal_directed) {
      ++stats.goal_iterations;
      double best = -std::numeric_limits<double>::infinity();
      for (std::size_t n = 0; n < nodes.size(); ++n) {
        const double score =
            nodes[n].progress - config.goal_revisit_penalty * nodes[n].goal_expansions;
        if (score > best) {
          best = score;
          chosen = static_cast<int>(n);
        }
      }
      Node& node = nodes[static_cast<std::size_t>(chosen)];
      ++node.goal_expansions;
      policy_rngs.clear();
      for (int i = 0; i < config.goal_candidates; ++i) policy_rngs.emplace_back(rng.next_u64());
      std::vector<const SceneState*> states(policy_rngs.size(), &node.scene);
      std::vector<sim::Rng*> rngs;
      for (sim::Rng& r : policy_rngs) rngs.push_back(&r);
      guide.evaluate(states, *space, rngs, outputs);
      for (const sim::HeuristicOutput& o : outputs) {
        Candidate c{o.sample.action, o.sample.primitive};
        (void)space->clip(c.action);
        candidates.push_back(c);
      }
    } else {
      sample.target_x = rng.uniform(-table_hx, table_hx);
      sample.target_y = rng.uniform(-table_hy, table_hy);
      sample.tool_x = rng.uniform(-work_hx, work_hx);
      sample.tool_y = rng.uniform(-work_hy, work_hy);
      sample.tool_yaw = rng.uniform(-M_PI, M_PI);
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t n = 0; n < nodes.size(); ++n) {
        const double d = weighted_distance(configuration_of(nodes[n].scene), sample, config);
        if (d < best) {
          best = d;
          chosen = static_cast<int>(n);
        }
      }
      for (int i = 0; i < config.random_candidates; ++i)
        candidates.push_back(random_action(*space, rng));
    }

    const std::size_t parent_index = static_cast<std::size_t>(chosen);
    const int depth = nodes[parent_index].depth + 1;
    double best_score = -std::numeric_limits<double>::infinity();
    Node best_child;
    bool have_child = false;
    for (const Candidate& c : candidates) {
      if (precheck_action(nodes[parent_index].scene, c.action, wc, config) != nullptr) {
        ++stats.prechecks_rejected;
        continue;
      }
      if (stats.expansions >= config.max_expansions) break;
      world.restore(nodes[parent_index].snapshot);
      (void)world.execute(c.action);
      ++stats.expansions;
      const sim::Outcome outcome = sim::judge(world, depth, reward);
      if (outcome == sim::Outcome::kDropped) {
        ++stats.drops_pruned;
        continue;
      }
      if (outcome == sim::Outcome::kSuccess && accept(chosen, c)) {
        done = true;
        break;
      }
      if (outcome != sim::Outcome::kRunning) {
        if (outcome == sim::Outcome::kTimeout) ++stats.timeouts_pruned;
        continue;
      }
      SceneState scene = world.scene_state();
      if (!state_changed(nodes[parent_index].scene, scene, config)) {
        ++stats.unchanged_pruned;
        continue;
      }
      const double progress = guide.value(scene);
      const double score =
          goal_directed ? progress : -weighted_distance(configuration_of(scene), sample, config);
      if (score > best_score) {
        best_score = score;
        best_child.snapshot = world.snapshot();
        best_child.scene = std::move(scene);
        best_child.parent = chosen;
        best_child.depth = depth;
        best_child.action = c.action;
        best_child.primitive = c.primitive;
        best_child.progress = progress;
        have_child = true;
      }
    }
    if (!done && have_child) nodes.push_back(std::move(best_child));
  }
  stats.nodes = static_cast<int>(nodes.size());
  stats.wall_s = elapsed_s();
  return result;
}

}  // namespace rhp::heuristic
