#include "rhp/sim/planner_thread.h"

#include <cerrno>
#include <cmath>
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
  previous_.task.objects.reserve(static_cast<std::size_t>(options_.max_objects));
  previous_.snapshot.objects.reserve(static_cast<std::size_t>(options_.max_objects));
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

bool PlannerThread::changed_materially(const PlanRequest& previous, const PlanRequest& next) const {
  if (!same_model(previous.task, next.task) || previous.actions_taken != next.actions_taken)
    return true;
  const WorldSnapshot& a = previous.snapshot;
  const WorldSnapshot& b = next.snapshot;
  if (a.objects.size() != b.objects.size() || a.jaw_closed != b.jaw_closed ||
      a.grasped != b.grasped)
    return true;
  const double dp = options_.material_position_m;
  // For small turns a unit quaternion's components change by at most half the angle.
  const double dq = options_.material_yaw_rad / 2.0;
  if (std::abs(a.gripper_x - b.gripper_x) > dp || std::abs(a.gripper_y - b.gripper_y) > dp ||
      std::abs(a.gripper_yaw - b.gripper_yaw) > options_.material_yaw_rad)
    return true;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    for (std::size_t k = 0; k < 3; ++k)
      if (std::abs(a.objects[i].position[k] - b.objects[i].position[k]) > dp) return true;
    for (std::size_t k = 0; k < 4; ++k)
      if (std::abs(a.objects[i].quaternion[k] - b.objects[i].quaternion[k]) > dq) return true;
  }
  return false;
}

bool PlannerThread::fresh_request_preempts(std::int64_t deadline_ns) const noexcept {
  if (!requests_.has_fresh()) return false;
  return fresh_material_.load(std::memory_order_acquire) ||
         fresh_deadline_ns_.load(std::memory_order_acquire) <= deadline_ns;
}

bool PlannerThread::submit(const PlanRequest& request) {
  const bool material = !have_previous_ || changed_materially(previous_, request);
  previous_ = request;
  have_previous_ = true;
  fresh_material_.store(material, std::memory_order_release);
  fresh_deadline_ns_.store(request.deadline_ns, std::memory_order_release);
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
  s.requests_deferred = requests_deferred_.load(std::memory_order_relaxed);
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
  const RolloutRecord* best = result.best();
  out.has_prediction = !result.fallback && best != nullptr && !best->predicted.empty();
  if (out.has_prediction) out.predicted = best->predicted.front();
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
    s.has_after_first = !r.predicted.empty();
    if (s.has_after_first) s.after_first = r.predicted.front();
    if (!r.predicted.empty()) {
      const SceneState& last = r.predicted.back();
      s.final_target_x = last.target().x;
      s.final_target_y = last.target().y;
      s.final_gripper_x = last.gripper.x;
      s.final_gripper_y = last.gripper.y;
    }
  }
  out.last_wave.clear();
  const int earlier = (result.waves - 1) * planner_.options().rollouts;
  for (const RolloutRecord& r : result.rollouts)
    if (r.index >= earlier)
      out.last_wave.push_back({r.index, static_cast<int>(r.actions.size()), r.truncated});
  (void)results_.publish();
  results_published_.fetch_add(1, std::memory_order_relaxed);
  if (final) {
    final_results_published_.fetch_add(1, std::memory_order_relaxed);
    if (out.deadline_missed) deadlines_missed_.fetch_add(1, std::memory_order_relaxed);
  }
}

void PlannerThread::run() {
  std::int64_t running_deadline_ns = PlanRequest::kNoDeadline;
  const TerminationCondition stale = TerminationCondition::predicate([this, &running_deadline_ns] {
    return fresh_request_preempts(running_deadline_ns) || stopping_.load(std::memory_order_acquire);
  });
  while (!stopping_.load(std::memory_order_acquire)) {
    while (sem_wait(&wake_) != 0 && errno == EINTR) {
    }
    if (stopping_.load(std::memory_order_acquire)) break;
    if (!requests_.update()) continue;  // woken for a request already taken
    const PlanRequest& request = requests_.front();
    running_deadline_ns = request.deadline_ns;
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
    // A request that arrived during the search without preempting it starts next.
    if (requests_.has_fresh()) requests_deferred_.fetch_add(1, std::memory_order_relaxed);
  }
}

}  // namespace rhp::sim
