#include "rhp/sim/planner.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace rhp::sim {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

const char* to_string(BatchMode mode) {
  switch (mode) {
    case BatchMode::kUnbatched:
      return "unbatched";
    case BatchMode::kPerWorker:
      return "per-worker";
    case BatchMode::kGathered:
      return "gathered";
  }
  return "unknown";
}

BatchMode parse_batch_mode(const std::string& text) {
  if (text == "unbatched") return BatchMode::kUnbatched;
  if (text == "per-worker") return BatchMode::kPerWorker;
  if (text == "gathered") return BatchMode::kGathered;
  throw std::invalid_argument("batch mode '" + text +
                              "' is not one of: unbatched, per-worker, gathered");
}

const RolloutRecord* SearchResult::best() const {
  for (const RolloutRecord& r : rollouts)
    if (r.index == best_index) return &r;
  return nullptr;
}

// One roll-out slot with its own World. Touched only by its owning worker during a pool job,
// and by the searching thread between jobs (the pool's mutex orders the two).
struct Planner::Lane {
  int id = 0;
  std::unique_ptr<World> world;
  Rng rng;
  SceneState state;
  HeuristicOutput out;
  RolloutRecord record;
  double discount = 1.0;
  int value_depth = -1;  ///< actions taken when `value` (v of the then state) was evaluated
  double value = 0.0;
  bool running = false;    ///< started, not ended, horizon not reached
  bool completed = false;  ///< ended early, or reached the horizon and was bootstrapped
};

// Per-worker scratch: heuristic (worker 0 owns the original, others clones), query buffers,
// time accumulators.
struct Planner::Worker {
  int id = 0;
  std::unique_ptr<Heuristic> heuristic;
  std::vector<Lane*> lanes;
  std::vector<Lane*> batch;
  std::vector<const SceneState*> states;
  std::vector<Rng*> rngs;
  std::vector<HeuristicOutput> outs;
  double physics_ms = 0.0;
  double heuristic_ms = 0.0;
  int heuristic_calls = 0;
  int heuristic_rows = 0;
  int actions = 0;
};

// A fixed pool: threads-1 helper threads; the caller of run() works as worker 0. run() returns
// when every worker has finished the job, rethrowing the first exception.
class Planner::Pool {
 public:
  explicit Pool(int threads) {
    for (int i = 1; i < threads; ++i) threads_.emplace_back([this, i] { loop(i); });
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) t.join();
  }
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  void run(const std::function<void(int)>& job) {
    if (threads_.empty()) {
      job(0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = &job;
      pending_ = static_cast<int>(threads_.size());
      ++generation_;
    }
    wake_.notify_all();
    std::exception_ptr mine;
    try {
      job(0);
    } catch (...) {
      mine = std::current_exception();
    }
    std::exception_ptr theirs;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      done_.wait(lock, [this] { return pending_ == 0; });
      job_ = nullptr;
      std::swap(theirs, error_);
    }
    if (mine) std::rethrow_exception(mine);
    if (theirs) std::rethrow_exception(theirs);
  }

 private:
  void loop(int id) {
    std::uint64_t seen = 0;
    for (;;) {
      const std::function<void(int)>* job = nullptr;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
        if (stopping_) return;
        seen = generation_;
        job = job_;
      }
      std::exception_ptr error;
      try {
        (*job)(id);
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(mutex_);
      if (error && !error_) error_ = error;
      if (--pending_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  const std::function<void(int)>* job_ = nullptr;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stopping_ = false;
  std::exception_ptr error_;
};

Planner::Planner(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim,
                 const PlannerOptions& options)
    : sim_(sim), options_(options) {
  if (!heuristic) throw std::invalid_argument("Planner: no heuristic");
  if (options_.rollouts < 1) throw std::invalid_argument("Planner: rollouts must be >= 1");
  if (options_.horizon < 1) throw std::invalid_argument("Planner: horizon must be >= 1");
  if (options_.threads < 1) throw std::invalid_argument("Planner: threads must be >= 1");
  if (options_.max_rollouts < 1) throw std::invalid_argument("Planner: max_rollouts must be >= 1");
  if (!(options_.edge_risk_margin_m >= 0.0 && options_.edge_risk_margin_m <= 0.2))
    throw std::invalid_argument("Planner: edge_risk_margin_m " +
                                std::to_string(options_.edge_risk_margin_m) +
                                " must be in [0, 0.2] m");
  if (!(options_.edge_risk_cost >= 0.0 && options_.edge_risk_cost <= 10.0))
    throw std::invalid_argument("Planner: edge_risk_cost " +
                                std::to_string(options_.edge_risk_cost) + " must be in [0, 10]");
  validate(sim_);
  options_.threads = std::min(options_.threads, options_.rollouts);
  for (int w = 0; w < options_.threads; ++w) {
    auto worker = std::make_unique<Worker>();
    worker->id = w;
    worker->heuristic = w == 0 ? std::move(heuristic) : workers_[0]->heuristic->clone();
    workers_.push_back(std::move(worker));
  }
  for (int l = 0; l < options_.rollouts; ++l) {
    auto lane = std::make_unique<Lane>();
    lane->id = l;
    workers_[static_cast<std::size_t>(l % options_.threads)]->lanes.push_back(lane.get());
    lanes_.push_back(std::move(lane));
  }
  pool_ = std::make_unique<Pool>(options_.threads);
}

Planner::~Planner() = default;

void Planner::prepare_lanes(const Task& task) {
  // The lanes' Worlds serve every root of the same model (objects and region): a root sets poses.
  if (have_task_ && same_model(task, task_)) return;
  for (auto& lane : lanes_) {
    lane->world = std::make_unique<World>(task, sim_.world);
    ++worlds_built_;
  }
  task_ = task;
  have_task_ = true;
}

bool Planner::stop_requested(Worker& /*worker*/) {
  if (abort_.load(std::memory_order_acquire)) return true;
  const StopReason reason = stop_->check(completed_.load(std::memory_order_relaxed));
  if (reason == StopReason::kNone) return false;
  int expected = 0;
  stop_reason_.compare_exchange_strong(expected, static_cast<int>(reason));
  abort_.store(true, std::memory_order_release);
  return true;
}

void Planner::reset_lanes(Worker& worker) {
  const auto start = Clock::now();
  for (Lane* lane : worker.lanes) {
    const int index = wave_ * options_.rollouts + lane->id;
    lane->completed = false;
    lane->running = index < index_limit_;
    if (!lane->running) continue;
    lane->world->restore(*root_snapshot_);
    lane->world->scene_state(lane->state);
    lane->rng = Rng::derive(seed_, static_cast<std::uint64_t>(index));
    lane->discount = 1.0;
    lane->value_depth = -1;
    RolloutRecord& r = lane->record;
    r.index = index;
    r.score = 0.0;
    r.bootstrap_value = 0.0;
    r.bootstrapped = false;
    r.truncated = false;
    r.outcome = Outcome::kRunning;
    r.actions.clear();
    r.rewards.clear();
    r.predicted.clear();
  }
  worker.physics_ms += ms_since(start);
}

void Planner::evaluate_lanes(Worker& worker, const std::vector<Lane*>& lanes, bool unbatched) {
  if (lanes.empty()) return;
  const auto start = Clock::now();
  const std::size_t rows = unbatched ? 1 : lanes.size();
  for (std::size_t first = 0; first < lanes.size(); first += rows) {
    const std::size_t n = std::min(rows, lanes.size() - first);
    worker.states.resize(n);
    worker.rngs.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      worker.states[i] = &lanes[first + i]->state;
      worker.rngs[i] = &lanes[first + i]->rng;
    }
    worker.heuristic->evaluate(worker.states, *space_, worker.rngs, worker.outs);
    if (worker.outs.size() != n)
      throw std::logic_error("Heuristic '" + worker.heuristic->name() +
                             "' returned a wrong number of outputs");
    for (std::size_t i = 0; i < n; ++i) {
      Lane& lane = *lanes[first + i];
      lane.out = worker.outs[i];
      lane.value = lane.out.value;
      lane.value_depth = static_cast<int>(lane.record.actions.size());
    }
    ++worker.heuristic_calls;
    worker.heuristic_rows += static_cast<int>(n);
  }
  worker.heuristic_ms += ms_since(start);
}

double edge_risk_cost(const SceneState& state, const PlannerOptions& options) {
  if (options.edge_risk_margin_m <= 0.0 || options.edge_risk_cost <= 0.0) return 0.0;
  double nearest = options.edge_risk_margin_m;
  for (const SceneObject& o : state.objects) {
    const double distance = std::min(state.table_size_x / 2.0 - std::abs(o.x),
                                     state.table_size_y / 2.0 - std::abs(o.y));
    nearest = std::min(nearest, distance);
  }
  const double share = 1.0 - std::max(nearest, 0.0) / options.edge_risk_margin_m;
  return options.edge_risk_cost * std::clamp(share, 0.0, 1.0);
}

// Executes step t (0-based) of each running lane of `worker`, using the lane's sampled action.
void Planner::step_lanes(Worker& worker, int t) {
  const RewardConfig& reward = sim_.reward;
  for (Lane* lane : worker.lanes) {
    if (!lane->running) continue;
    if (stop_requested(worker)) return;
    const auto start = Clock::now();
    Action action = t == 0 && first_action_ != nullptr ? *first_action_ : lane->out.sample.action;
    space_->clip(action);
    lane->world->execute(action);
    const Outcome outcome = judge(*lane->world, actions_taken_ + t + 1, reward);
    lane->world->scene_state(lane->state);
    // A drop already costs its reward; a success near an edge is as uncertain as any state.
    const double r = reward_for(outcome, reward) -
                     (outcome != Outcome::kDropped ? edge_risk_cost(lane->state, options_) : 0.0);
    worker.physics_ms += ms_since(start);
    ++worker.actions;
    RolloutRecord& rec = lane->record;
    rec.actions.push_back(action);
    rec.rewards.push_back(r);
    rec.score += lane->discount * r;
    lane->discount *= reward.discount;
    if (options_.keep_predicted_states) rec.predicted.push_back(lane->state);
    if (outcome != Outcome::kRunning) {
      rec.outcome = outcome;
      lane->running = false;
      lane->completed = true;
    }
  }
}

// Roll-outs that reached the horizon: add gamma^H v(s_H) (lane->out holds the query of s_H).
void Planner::finish_lane(Lane& lane, bool bootstrap) {
  if (!lane.running) return;
  if (bootstrap) {
    lane.record.bootstrap_value = lane.out.value;
    lane.record.bootstrapped = true;
    lane.record.score += lane.discount * lane.out.value;
  }
  lane.running = false;
  lane.completed = bootstrap;
}

void Planner::run_wave_per_worker(Worker& worker) {
  reset_lanes(worker);
  const bool unbatched = options_.batch == BatchMode::kUnbatched;
  for (int t = 0; t <= options_.horizon; ++t) {
    worker.batch.clear();
    for (Lane* lane : worker.lanes)
      if (lane->running) worker.batch.push_back(lane);
    if (worker.batch.empty()) return;
    if (stop_requested(worker)) return;
    evaluate_lanes(worker, worker.batch, unbatched);
    if (t == options_.horizon) {
      for (Lane* lane : worker.batch) finish_lane(*lane, true);
      return;
    }
    step_lanes(worker, t);
    if (abort_.load(std::memory_order_acquire)) return;
  }
}

void Planner::collect_wave() {
  const double gamma = sim_.reward.discount;
  for (auto& lane : lanes_) {
    if (lane->completed) {
      result_.rollouts.push_back(lane->record);
    } else if (lane->running && lane->value_depth >= 1) {
      // Cut short by the stop: keep the first value_depth actions, bootstrapped at s_d.
      const auto d = static_cast<std::size_t>(lane->value_depth);
      RolloutRecord rec = lane->record;
      rec.actions.resize(d);
      rec.rewards.resize(d);
      if (rec.predicted.size() > d) rec.predicted.resize(d);
      rec.score = 0.0;
      double discount = 1.0;
      for (double r : rec.rewards) {
        rec.score += discount * r;
        discount *= gamma;
      }
      rec.bootstrap_value = lane->value;
      rec.bootstrapped = true;
      rec.truncated = true;
      rec.score += discount * lane->value;
      result_.rollouts.push_back(std::move(rec));
    }
    lane->completed = false;
    lane->running = false;
  }
}

void Planner::count_rollouts() {
  result_.rollouts_completed = 0;
  result_.rollouts_truncated = 0;
  for (const RolloutRecord& r : result_.rollouts) {
    if (r.truncated)
      ++result_.rollouts_truncated;
    else
      ++result_.rollouts_completed;
  }
}

void Planner::update_best() {
  const RolloutRecord* best = nullptr;
  for (const RolloutRecord& r : result_.rollouts) {
    // Roll-outs are in index order: strict > keeps the lowest index among equal scores. A NaN
    // score never wins.
    if (std::isnan(r.score)) continue;
    if (best == nullptr || r.score > best->score) best = &r;
  }
  if (best == nullptr) return;
  result_.action = best->actions.front();
  result_.score = best->score;
  result_.best_index = best->index;
  result_.fallback = false;
}

const SearchResult& Planner::search(const SearchRoot& root, const ActionSpace& space,
                                    const TerminationCondition& stop, const WaveCallback& on_wave) {
  const auto start = Clock::now();
  if (root.task == nullptr || root.snapshot == nullptr)
    throw std::invalid_argument("Planner::search: root needs a task and a snapshot");
  if (root.snapshot->objects.size() != root.task->objects.size())
    throw std::invalid_argument("Planner::search: snapshot has " +
                                std::to_string(root.snapshot->objects.size()) +
                                " objects, task has " + std::to_string(root.task->objects.size()));
  prepare_lanes(*root.task);

  root_snapshot_ = root.snapshot;
  space_ = &space;
  stop_ = &stop;
  actions_taken_ = root.actions_taken;
  seed_ = root.seed;
  first_action_ = root.first_action;
  index_limit_ = std::min(stop.max_rollouts(), options_.max_rollouts);
  abort_.store(false);
  completed_.store(0);
  stop_reason_.store(0);
  for (auto& w : workers_) {
    w->physics_ms = w->heuristic_ms = 0.0;
    w->heuristic_calls = w->heuristic_rows = w->actions = 0;
  }
  result_.rollouts.clear();
  result_.action = Action{};
  result_.score = 0.0;
  result_.best_index = -1;
  result_.fallback = true;
  result_.rollouts_started = 0;
  result_.rollouts_completed = 0;
  result_.rollouts_truncated = 0;
  result_.waves = 0;
  result_.stop = StopReason::kNone;

  const int n = options_.rollouts;
  const std::function<void(int)> per_worker_wave = [this](int w) {
    run_wave_per_worker(*workers_[static_cast<std::size_t>(w)]);
  };
  const std::function<void(int)> reset_job = [this](int w) {
    reset_lanes(*workers_[static_cast<std::size_t>(w)]);
  };
  int step_t = 0;
  const std::function<void(int)> step_job = [this, &step_t](int w) {
    step_lanes(*workers_[static_cast<std::size_t>(w)], step_t);
  };

  // Wave durations are measured on the stop condition's clock, the one its deadline is on.
  std::int64_t last_wave_ns = 0;
  StopReason reason = StopReason::kNone;
  for (wave_ = 0;; ++wave_) {
    const int first = wave_ * n;
    if (first >= index_limit_) {
      reason = StopReason::kRolloutLimit;
      break;
    }
    reason = stop.check(completed_.load());
    if (reason != StopReason::kNone) break;
    if (wave_ > 0 && options_.skip_unfinishable_waves && stop.has_deadline()) {
      if (last_wave_ns > stop.remaining_ns()) {
        reason = StopReason::kDeadline;
        break;
      }
    }
    const std::int64_t wave_start_ns = stop.clock().now_ns();
    ++result_.waves;
    result_.rollouts_started += std::min(n, index_limit_ - first);

    if (options_.batch == BatchMode::kGathered) {
      pool_->run(reset_job);
      Worker& w0 = *workers_[0];
      for (int t = 0; t <= options_.horizon && !abort_.load(); ++t) {
        w0.batch.clear();
        for (auto& lane : lanes_)
          if (lane->running) w0.batch.push_back(lane.get());
        if (w0.batch.empty() || stop_requested(w0)) break;
        evaluate_lanes(w0, w0.batch, false);
        if (t == options_.horizon) {
          for (Lane* lane : w0.batch) finish_lane(*lane, true);
          break;
        }
        step_t = t;
        pool_->run(step_job);
      }
    } else {
      pool_->run(per_worker_wave);
    }
    collect_wave();
    update_best();
    count_rollouts();
    completed_.store(result_.rollouts_completed);
    last_wave_ns = stop.clock().now_ns() - wave_start_ns;
    if (abort_.load()) {
      reason = static_cast<StopReason>(stop_reason_.load());
      break;
    }
    if (on_wave) {
      result_.elapsed_ms = ms_since(start);
      on_wave(result_);
    }
  }
  result_.stop = reason;
  count_rollouts();

  if (result_.fallback) {
    // No completed or truncated roll-out: the policy's sample at the root, drawn from roll-out 0's
    // stream.
    Worker& w0 = *workers_[0];
    Lane& lane = *lanes_[0];
    const auto t0 = Clock::now();
    lane.world->restore(*root_snapshot_);
    lane.world->scene_state(lane.state);
    w0.physics_ms += ms_since(t0);
    lane.rng = Rng::derive(seed_, 0);
    w0.batch.assign(1, &lane);
    evaluate_lanes(w0, w0.batch, false);
    result_.action = lane.out.sample.action;
    space.clip(result_.action);
    result_.score = lane.out.value;
  }

  result_.physics_ms = result_.heuristic_ms = 0.0;
  result_.heuristic_calls = result_.heuristic_rows = result_.actions_simulated = 0;
  for (const auto& w : workers_) {
    result_.physics_ms += w->physics_ms;
    result_.heuristic_ms += w->heuristic_ms;
    result_.heuristic_calls += w->heuristic_calls;
    result_.heuristic_rows += w->heuristic_rows;
    result_.actions_simulated += w->actions;
  }
  result_.elapsed_ms = ms_since(start);
  root_snapshot_ = nullptr;
  first_action_ = nullptr;
  space_ = nullptr;
  stop_ = nullptr;
  return result_;
}

RhpAgent::RhpAgent(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim,
                   const PlannerOptions& options, double budget_ms)
    : heuristic_name_(heuristic ? heuristic->name() : std::string()),
      planner_(std::move(heuristic), sim, options),
      budget_ms_(budget_ms) {
  if (!(budget_ms_ >= 0.0)) throw std::invalid_argument("RhpAgent: budget_ms must be >= 0");
}

std::string RhpAgent::name() const {
  std::ostringstream out;
  const PlannerOptions& o = planner_.options();
  out << heuristic_name_ << "+rhp(N=" << o.rollouts << ",H=" << o.horizon << ",budget=";
  if (budget_ms_ > 0.0)
    out << budget_ms_ << "ms";
  else
    out << "none";
  out << ",threads=" << o.threads << ")";
  return out.str();
}

std::uint64_t RhpAgent::decision_seed(std::uint64_t seed, int decision_index) {
  return Rng::derive(seed, static_cast<std::uint64_t>(decision_index)).next_u64();
}

Decision RhpAgent::decide(const Observation& observation, const ActionSpace& space,
                          std::uint64_t seed, int decision_index) {
  const auto start = Clock::now();
  const TerminationCondition stop =
      budget_ms_ > 0.0 ? TerminationCondition::deadline(
                             start + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double, std::milli>(budget_ms_)))
                       : TerminationCondition::rollout_limit(planner_.options().rollouts);
  if (observation.model == nullptr)
    throw std::invalid_argument("RhpAgent::decide: the observation has no model task");
  // Exact execution plans from the executed state itself; otherwise the root is the model in the
  // observed scene (real-to-sim).
  const WorldSnapshot* snapshot = observation.exact_state;
  if (snapshot == nullptr) {
    root_ = World::snapshot_of_scene(*observation.model, planner_.sim_config().world,
                                     observation.scene);
    snapshot = &root_;
  }
  SearchRoot root;
  root.task = observation.model;
  root.snapshot = snapshot;
  root.actions_taken = observation.actions_taken;
  root.seed = decision_seed(seed, decision_index);
  last_ = &planner_.search(root, space, stop);
  Decision d;
  d.action = last_->action;
  d.score = last_->score;
  d.rollouts = last_->rollouts_completed;
  d.decision_ms = ms_since(start);
  return d;
}

}  // namespace rhp::sim
