#include "rhp/app/planner_decision_source.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>

#include "rhp/rt/rt_setup.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::app {
namespace {

/// Places the calling thread on `cpus` for its lifetime and restores its previous set after.
class ScopedCpuSet {
 public:
  explicit ScopedCpuSet(const std::vector<int>& cpus) {
    if (cpus.empty()) return;
    previous_ = rt::thread_cpus();
    const rt::RtStepResult placed = rt::set_thread_cpus(cpus);
    if (!placed.ok) throw rt::RtSetupError("planner threads: " + placed.message);
  }
  ~ScopedCpuSet() {
    if (!previous_.empty()) (void)rt::set_thread_cpus(previous_);
  }
  ScopedCpuSet(const ScopedCpuSet&) = delete;
  ScopedCpuSet& operator=(const ScopedCpuSet&) = delete;

 private:
  std::vector<int> previous_;
};

std::unique_ptr<sim::PlannerThread> start_planner(std::unique_ptr<sim::Heuristic> heuristic,
                                                  const PlannerServiceOptions& o) {
  const ScopedCpuSet placement(o.cpus);
  sim::PlannerThreadOptions thread_options;
  thread_options.clock = o.clock;
  return std::make_unique<sim::PlannerThread>(std::move(heuristic), o.sim, o.space, o.planner,
                                              thread_options);
}

}  // namespace

PlannerServiceOptions cell_planner_options(const DaemonSettings& settings,
                                           const std::string& cell_path) {
  PlannerServiceOptions po;
  po.sim = sim::SimConfig{};
  sim::apply_cell_gripper(po.sim, cell_path);
  po.space = sim::parse_action_space_kind(settings.planner.action_space);
  po.planner.rollouts = settings.planner.rollouts;
  po.planner.horizon = settings.planner.horizon;
  po.planner.threads = settings.executive.planner.threads;
  po.seed = settings.daemon.task_seed;
  po.max_candidates = settings.executive.executive.max_candidates;
  return po;
}

sim::Task planner_model_task(const sim::SceneState& root,
                             const std::vector<sim::ObjectPrior>& priors) {
  sim::Task task = sim::model_task_from_scene(root, priors);
  for (sim::ObjectSpec& o : task.objects) o.x = o.y = o.yaw = 0.0;
  task.gripper_x = task.gripper_y = task.gripper_yaw = 0.0;
  return task;
}

std::vector<rt::Candidate> rank_candidates(const sim::PlanResult& result, int max_candidates) {
  std::vector<rt::Candidate> ranked;
  if (max_candidates < 1) return ranked;
  if (result.rollouts.empty()) {
    rt::Candidate c;
    c.action = result.action;
    c.score = result.score;
    ranked.push_back(c);
    return ranked;
  }
  std::vector<std::size_t> order(result.rollouts.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return result.rollouts[a].score > result.rollouts[b].score;
  });
  for (const std::size_t i : order) {
    const sim::RolloutSummary& r = result.rollouts[i];
    const bool seen = std::any_of(ranked.begin(), ranked.end(), [&](const rt::Candidate& c) {
      return c.action == r.first_action;
    });
    if (seen) continue;
    rt::Candidate c;
    c.action = r.first_action;
    c.score = r.score;
    c.has_prediction = r.has_after_first;
    if (r.has_after_first) c.predicted = r.after_first;
    ranked.push_back(std::move(c));
    if (static_cast<int>(ranked.size()) >= max_candidates) break;
  }
  return ranked;
}

const lockfree::Clock& PlannerDecisionSource::clock() const {
  return options_.clock != nullptr ? *options_.clock : lockfree::monotonic_clock();
}

PlannerDecisionSource::PlannerDecisionSource(std::unique_ptr<sim::Heuristic> heuristic,
                                             const PlannerServiceOptions& options)
    : options_(options) {
  if (options.max_candidates < 1)
    throw std::invalid_argument("PlannerDecisionSource: max_candidates must be >= 1");
  thread_ = start_planner(std::move(heuristic), options_);
}

PlannerDecisionSource::~PlannerDecisionSource() = default;

void PlannerDecisionSource::set_priors(std::map<std::int32_t, sim::ObjectPrior> priors_by_id) {
  options_.priors_by_id = std::move(priors_by_id);
}

void PlannerDecisionSource::cancel() {
  thread_->cancel();
}

void PlannerDecisionSource::hold_decisions_until(std::int64_t until_ns) noexcept {
  hold_until_ns_.store(until_ns, std::memory_order_relaxed);
}

void PlannerDecisionSource::request(const rt::DecisionRequest& request) {
  const bool reroot = request.has_observed_start;
  const scene::SceneState& root = reroot ? request.observed_start : request.root;
  priors_.clear();
  for (const scene::SceneObject& o : root.objects) {
    const auto it = options_.priors_by_id.find(o.id);
    priors_.push_back(it != options_.priors_by_id.end() ? it->second : options_.default_prior);
  }
  scratch_.id = request.id;
  scratch_.task = planner_model_task(root, priors_);
  scratch_.snapshot = sim::World::snapshot_of_scene(scratch_.task, options_.sim.world, root);
  if (reroot) {
    // The executing action from the observation at its start, in the planner's model: the
    // root is one simulated action away from an observation, never a chain of predictions.
    if (!reroot_world_ || !sim::same_model(reroot_model_, scratch_.task)) {
      reroot_model_ = scratch_.task;
      reroot_world_ = std::make_unique<sim::World>(reroot_model_, options_.sim.world);
    }
    reroot_world_->restore(scratch_.snapshot);
    (void)reroot_world_->execute(request.executing);
    scratch_.snapshot = reroot_world_->snapshot();
    ++rerooted_;
  }
  scratch_.actions_taken = request.actions_taken;
  scratch_.seed = sim::Rng::derive(options_.seed, request.id).next_u64();
  scratch_.deadline_ns = request.deadline_ns;
  requested_ns_ = clock().now_ns();
  (void)thread_->submit(scratch_);
  awaited_id_ = request.id;
  awaited_request_ = request;
  awaited_priors_ = priors_;
}

bool PlannerDecisionSource::poll(rt::Decision& out) {
  const std::int64_t hold = hold_until_ns_.load(std::memory_order_relaxed);
  if (hold != 0 && clock().now_ns() < hold) return false;  // a held planner: nothing arrives
  const sim::PlanResult* result = thread_->poll();
  if (result == nullptr || !result->final || result->request_id != awaited_id_ ||
      result->request_id == delivered_id_)
    return false;
  delivered_id_ = result->request_id;
  last_delivered_ = *result;
  delivered_request_ = awaited_request_;
  delivered_seed_ =
      scratch_.seed;  // scratch_ holds the awaited request's (a newer one replaces both)
  delivered_priors_ = awaited_priors_;
  const double latency_ms = static_cast<double>(result->published_ns - requested_ns_) / 1e6;
  timing_.last_ms = latency_ms;
  timing_.total_ms += latency_ms;
  ++timing_.delivered;
  out.request_id = result->request_id;
  out.deadline_missed = result->deadline_missed;
  out.ranked = rank_candidates(*result, options_.max_candidates);
  return true;
}

}  // namespace rhp::app
