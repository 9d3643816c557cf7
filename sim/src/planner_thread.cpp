#include "rhp/sim/planner_thread.h"

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>

namespace rhp::sim {
namespace {

double ms_between(std::int64_t a_ns, std::int64_t b_ns) {
  return static_cast<double>(b_ns - a_ns) * 1e-6;
}

}  // namespace

PlannerThread::PlannerThread(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim,
                             ActionSpaceKind space, const PlannerOptions& planner,
                             const PlannerThreadOptions& options)
    : sim_(sim),
      space_(make_action_space(space, sim.actions)),
      planner_(std::move(heuristic), sim, planner),
      options_(options),
      clock_(options.clock != nullptr ? *options.clock : lockfree::monotonic_clock()) {
  if (options_.max_objects < 1 || options_.max_summaries < 0)
    throw std::invalid_argument("PlannerThread: max_objects must be >= 1, max_summaries >= 0");
  requests_.for_each_slot([&](PlanRequest& r) {
    r.task.objects.reserve(static_cast<std::size_t>(options_.max_objects));
    r.snapshot.objects.reserve(static_cast<std::size_t>(options_.max_objects));
  });
  results_.for_each_slot(
      [&](PlanResult& r) { r.rollouts.reserve(static_cast<std::size_t>(options_.max_summaries)); });
  if (sem_init(&wake_, 0, 0) != 0)
    throw std::runtime_error(std::string("PlannerThread: sem_init failed: ") +
                             std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

PlannerThread::~PlannerThread() {
  stopping_.store(true, std::memory_order_release);
  shutdown_.cancel();
  sem_post(&wake_);
  if (thread_.joinable()) thread_.join();
  sem_destroy(&wake_);
}

bool PlannerThread::submit(const PlanRequest& request) {
  PlanRequest& slot = requests_.back();
  // Member-wise copy-assignment: the vectors inside Task and WorldSnapshot reuse the slot's
  // reserved capacity, so this does not allocate for scenes of up to max_objects objects.
  slot = request;
  slot.submitted_ns = clock_.now_ns();
  const bool overwritten = requests_.publish();
  requests_submitted_.fetch_add(1, std::memory_order_relaxed);
  if (overwritten) requests_overwritten_.fetch_add(1, std::memory_order_relaxed);
  sem_post(&wake_);
  return overwritten;
}

const PlanResult* PlannerThread::poll() noexcept {
  (void)results_.update();
  const PlanResult& front = results_.front();
  return front.valid ? &front : nullptr;
}

void PlannerThread::cancel() noexcept {
  cancel_epoch_.fetch_add(1, std::memory_order_acq_rel);
}

PlannerThreadStats PlannerThread::stats() const noexcept {
  PlannerThreadStats s;
  s.requests_submitted = requests_submitted_.load(std::memory_order_relaxed);
  s.requests_overwritten = requests_overwritten_.load(std::memory_order_relaxed);
  s.searches_started = searches_started_.load(std::memory_order_relaxed);
  s.searches_stale = searches_stale_.load(std::memory_order_relaxed);
  s.searches_cancelled = searches_cancelled_.load(std::memory_order_relaxed);
  s.results_published = results_published_.load(std::memory_order_relaxed);
  s.final_results_published = final_results_published_.load(std::memory_order_relaxed);
  s.deadlines_missed = deadlines_missed_.load(std::memory_order_relaxed);
  return s;
}

void PlannerThread::publish(const SearchResult& result, const PlanRequest& request,
                            std::int64_t started_ns, bool final, StopReason reason) {
  PlanResult& out = results_.back();
  const std::int64_t now_ns = clock_.now_ns();
  out.request_id = request.id;
  out.valid = true;
  out.final = final;
  out.fallback = result.fallback;
  out.action = result.action;
  out.score = result.score;
  out.best_index = result.best_index;
  out.rollouts_completed = result.rollouts_completed;
  out.rollouts_truncated = result.rollouts_truncated;
  out.waves = result.waves;
  out.stop = reason;
  out.queue_ms = ms_between(request.submitted_ns, started_ns);
  out.search_ms = ms_between(started_ns, now_ns);
  out.deadline_missed = now_ns > request.deadline_ns;
  out.published_ns = now_ns;
  const std::size_t n =
      std::min(result.rollouts.size(), static_cast<std::size_t>(options_.max_summaries));
  out.rollouts.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const RolloutRecord& r = result.rollouts[i];
    RolloutSummary& s = out.rollouts[i];
    s.index = r.index;
    s.first_action = r.actions.front();
    s.score = r.score;
    s.length = static_cast<int>(r.actions.size());
    s.outcome = r.outcome;
    s.bootstrapped = r.bootstrapped;
    s.truncated = r.truncated;
    if (!r.predicted.empty()) {
      const SceneState& last = r.predicted.back();
      s.final_target_x = last.target().x;
      s.final_target_y = last.target().y;
      s.final_gripper_x = last.gripper.x;
      s.final_gripper_y = last.gripper.y;
    }
  }
  (void)results_.publish();
  results_published_.fetch_add(1, std::memory_order_relaxed);
  if (final) {
    final_results_published_.fetch_add(1, std::memory_order_relaxed);
    if (out.deadline_missed) deadlines_missed_.fetch_add(1, std::memory_order_relaxed);
  }
}

void PlannerThread::run() {
  const TerminationCondition stale = TerminationCondition::predicate(
      [this] { return requests_.has_fresh() || stopping_.load(std::memory_order_acquire); });
  while (!stopping_.load(std::memory_order_acquire)) {
    while (sem_wait(&wake_) != 0 && errno == EINTR) {
    }
    if (stopping_.load(std::memory_order_acquire)) break;
    if (!requests_.update()) continue;  // woken for a request already taken
    const PlanRequest& request = requests_.front();
    const std::int64_t started_ns = clock_.now_ns();
    searches_started_.fetch_add(1, std::memory_order_relaxed);
    const std::uint64_t epoch = cancel_epoch_.load(std::memory_order_acquire);
    const TerminationCondition cancelled = TerminationCondition::predicate(
        [this, epoch] { return cancel_epoch_.load(std::memory_order_acquire) != epoch; });
    TerminationCondition stop = stale | TerminationCondition::cancelled_by(shutdown_);
    if (request.deadline_ns != PlanRequest::kNoDeadline) {
      stop = stop | TerminationCondition::deadline_ns(request.deadline_ns, clock_);
    } else {
      stop = stop | TerminationCondition::rollout_limit(planner_.options().rollouts);
    }
    stop = stop | cancelled;
    SearchRoot root;
    root.task = &request.task;
    root.snapshot = &request.snapshot;
    root.actions_taken = request.actions_taken;
    root.seed = request.seed;
    const SearchResult& result =
        planner_.search(root, *space_, stop, [&](const SearchResult& so_far) {
          publish(so_far, request, started_ns, false, StopReason::kNone);
        });
    const bool cancelled_flag = cancel_epoch_.load(std::memory_order_acquire) != epoch;
    if (result.stop == StopReason::kPredicate && !cancelled_flag) {
      // A newer request is waiting (or the thread is stopping): this result is stale.
      searches_stale_.fetch_add(1, std::memory_order_relaxed);
      continue;  // the newer request's submit() has posted the semaphore
    }
    StopReason reason = result.stop;
    if (cancelled_flag || reason == StopReason::kCancelled) {
      reason = StopReason::kCancelled;
      searches_cancelled_.fetch_add(1, std::memory_order_relaxed);
    }
    publish(result, request, started_ns, true, reason);
  }
}

}  // namespace rhp::sim
