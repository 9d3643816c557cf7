// The planner thread: results through the wait-free mailbox, identical to a direct search; a
// stale request dropped when a newer one arrives; cancel.
#include <gtest/gtest.h>

#include <future>
#include <memory>
#include <thread>

#include "planner_fixture.h"
#include "rhp/sim/planner_thread.h"

namespace rhp::sim::test {
namespace {

using Clock = std::chrono::steady_clock;

/// Polls until a final result for `id` arrives (the poll itself never blocks; the test sleeps
/// between polls). Gives up after a minute so that a broken planner fails instead of hanging.
const PlanResult* wait_final(PlannerThread& planner, std::uint64_t id,
                             std::vector<std::uint64_t>* seen_ids = nullptr) {
  const auto give_up = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < give_up) {
    const PlanResult* r = planner.poll();
    if (r != nullptr && seen_ids != nullptr &&
        (seen_ids->empty() || seen_ids->back() != r->request_id))
      seen_ids->push_back(r->request_id);
    if (r != nullptr && r->final && r->request_id == id) return r;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return nullptr;
}

PlanRequest make_request(const SimConfig& sim, const Task& task, std::uint64_t id) {
  PlanRequest req;
  req.id = id;
  req.task = task;
  req.snapshot = World(task, sim.world).snapshot();
  req.seed = 40 + id;
  return req;
}

TEST(PlannerThread, PublishesTheSameResultAsADirectSearch) {
  SimConfig sim;
  PlannerOptions o;
  o.threads = 2;
  PlannerThread thread(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim,
                       ActionSpaceKind::kContinuous, o);
  EXPECT_EQ(thread.poll(), nullptr);
  const Task task = generated_task(sim, 31);
  const PlanRequest req = make_request(sim, task, 1);
  thread.submit(req);
  const PlanResult* r = wait_final(thread, 1);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->rollouts_completed, 8);
  EXPECT_EQ(r->rollouts.size(), 8u);
  EXPECT_EQ(r->stop, StopReason::kRolloutLimit);
  EXPECT_FALSE(r->fallback);

  Planner direct(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim, PlannerOptions{});
  const auto space = make_action_space(ActionSpaceKind::kContinuous, sim.actions);
  SearchRoot root{&req.task, &req.snapshot, 0, req.seed};
  const SearchResult& expected =
      direct.search(root, *space, TerminationCondition::rollout_limit(8));
  EXPECT_EQ(r->action, expected.action);
  EXPECT_EQ(r->score, expected.score);
  for (std::size_t i = 0; i < r->rollouts.size(); ++i) {
    EXPECT_EQ(r->rollouts[i].index, expected.rollouts[i].index);
    EXPECT_EQ(r->rollouts[i].first_action, expected.rollouts[i].actions.front());
    EXPECT_EQ(r->rollouts[i].score, expected.rollouts[i].score);
    // The scene after each roll-out's first action travels with the result (asking ahead
    // needs no re-simulation).
    ASSERT_TRUE(r->rollouts[i].has_after_first);
    const SceneState& after = expected.rollouts[i].predicted.front();
    EXPECT_EQ(r->rollouts[i].after_first.target().x, after.target().x);
    EXPECT_EQ(r->rollouts[i].after_first.gripper.yaw, after.gripper.yaw);
  }
  ASSERT_TRUE(r->has_prediction);
  EXPECT_EQ(r->predicted.target().x, expected.best()->predicted.front().target().x);
  EXPECT_EQ(r->predicted.gripper.x, expected.best()->predicted.front().gripper.x);
  // The result stays put until the next poll.
  const PlanResult* again = thread.poll();
  EXPECT_EQ(again, r);
  const PlannerThreadStats s = thread.stats();
  EXPECT_EQ(s.requests_submitted, 1u);
  EXPECT_EQ(s.final_results_published, 1u);
  EXPECT_EQ(s.searches_stale, 0u);
}

TEST(PlannerThread, DropsAStaleRequestWhenANewerOneArrives) {
  SimConfig sim;
  auto gate = std::make_shared<GatedHeuristic::Gate>();
  PlannerThread thread(std::make_unique<GatedHeuristic>(sim, gate), sim,
                       ActionSpaceKind::kContinuous, PlannerOptions{});
  const Task task = generated_task(sim, 32);
  thread.submit(make_request(sim, task, 1));
  gate->wait_entered();  // request 1's search is in progress, held in its first query
  thread.submit(make_request(sim, task, 2));
  gate->release();
  std::vector<std::uint64_t> seen;
  const PlanResult* r = wait_final(thread, 2, &seen);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->rollouts_completed, 8);
  for (std::uint64_t id : seen) EXPECT_EQ(id, 2u) << "a result of the stale request was published";
  const PlannerThreadStats s = thread.stats();
  EXPECT_EQ(s.searches_stale, 1u);
  EXPECT_EQ(s.searches_started, 2u);
  EXPECT_EQ(s.final_results_published, 1u);
}

// Submission policy: an unchanged root re-submitted with a later deadline does not preempt the
// running search (it finishes to its deadline, then the new one runs); a root that moved does.
struct PolicyRun {
  PlannerThreadStats stats;
  bool second_final = false;
};

PolicyRun run_two_requests(double gripper_shift_m, std::int64_t second_deadline_offset_ns,
                           bool expect_preempt) {
  SimConfig sim;
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 2;
  o.max_rollouts = 1000000;
  lockfree::ManualClock clock(50 * lockfree::kNsPerSecond);
  PlannerThreadOptions to;
  to.clock = &clock;
  auto gate = std::make_shared<GatedHeuristic::Gate>();
  PlannerThread thread(std::make_unique<GatedHeuristic>(sim, gate), sim,
                       ActionSpaceKind::kContinuous, o, to);
  const Task task = generated_task(sim, 37);
  PlanRequest first = make_request(sim, task, 1);
  first.deadline_ns = clock.now_ns() + 1'000'000;
  thread.submit(first);
  gate->wait_entered();  // the first search is running
  PlanRequest second = make_request(sim, task, 2);
  second.snapshot.gripper_x += gripper_shift_m;
  second.deadline_ns = first.deadline_ns + second_deadline_offset_ns;
  thread.submit(second);
  gate->release();
  // Virtual time stays before the first deadline until the first search has shown what it does
  // with the pending request: stopped for it (preempted), or finished a wave with it pending.
  const auto give_up = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < give_up && (expect_preempt ? thread.stats().searches_started < 2
                                                   : thread.stats().results_published < 1))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  clock.set(second.deadline_ns + 1);  // both deadlines pass
  PolicyRun run;
  run.second_final = wait_final(thread, 2) != nullptr;
  run.stats = thread.stats();
  return run;
}

TEST(PlannerThread, AnUnchangedRootWithALaterDeadlineWaitsForTheRunningSearch) {
  const PolicyRun run = run_two_requests(0.001, 5'000'000, false);  // 1 mm: not a material change
  ASSERT_TRUE(run.second_final);
  EXPECT_EQ(run.stats.searches_stale, 0u);
  EXPECT_EQ(run.stats.searches_started, 2u);
  EXPECT_EQ(run.stats.final_results_published, 2u);  // the first search finished too
  EXPECT_EQ(run.stats.requests_deferred, 1u);
}

TEST(PlannerThread, AMovedRootPreemptsTheRunningSearch) {
  const PolicyRun run = run_two_requests(0.02, 5'000'000, true);  // the tool moved 2 cm
  ASSERT_TRUE(run.second_final);
  EXPECT_EQ(run.stats.searches_stale, 1u);
  EXPECT_EQ(run.stats.final_results_published, 1u);
}

TEST(PlannerThread, AnEarlierDeadlinePreemptsEvenForAnUnchangedRoot) {
  const PolicyRun run = run_two_requests(0.0, -500'000, true);
  ASSERT_TRUE(run.second_final);
  EXPECT_EQ(run.stats.searches_stale, 1u);
  EXPECT_EQ(run.stats.final_results_published, 1u);
}

TEST(PlannerThread, UnreadRequestIsOverwritten) {
  SimConfig sim;
  auto gate = std::make_shared<GatedHeuristic::Gate>();
  PlannerThread thread(std::make_unique<GatedHeuristic>(sim, gate), sim, ActionSpaceKind::kDiscrete,
                       PlannerOptions{});
  const Task task = generated_task(sim, 33);
  thread.submit(make_request(sim, task, 1));
  gate->wait_entered();
  // While request 1 runs, 2 and 3 arrive; 2 is never taken.
  EXPECT_FALSE(thread.submit(make_request(sim, task, 2)));
  EXPECT_TRUE(thread.submit(make_request(sim, task, 3)));
  gate->release();
  const PlanResult* r = wait_final(thread, 3);
  ASSERT_NE(r, nullptr);
  const PlannerThreadStats s = thread.stats();
  EXPECT_EQ(s.requests_overwritten, 1u);
  EXPECT_EQ(s.searches_started, 2u);  // 1 (stale) and 3
  EXPECT_EQ(s.searches_stale, 1u);
}

TEST(PlannerThread, CancelPublishesBestSoFarAsFinal) {
  SimConfig sim;
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 2;
  o.max_rollouts = 1000000;
  PlannerThread thread(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim,
                       ActionSpaceKind::kContinuous, o);
  PlanRequest req = make_request(sim, generated_task(sim, 34), 7);
  // anytime: waves until cancelled
  req.deadline_ns = lockfree::monotonic_now_ns() + 3600 * lockfree::kNsPerSecond;
  thread.submit(req);
  // Wait for a best-so-far, then cancel.
  const auto give_up = Clock::now() + std::chrono::seconds(60);
  const PlanResult* r = nullptr;
  while (Clock::now() < give_up) {
    r = thread.poll();
    if (r != nullptr && r->rollouts_completed >= 4) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_NE(r, nullptr);
  EXPECT_FALSE(r->final);
  EXPECT_FALSE(r->fallback);
  thread.cancel();
  r = wait_final(thread, 7);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->stop, StopReason::kCancelled);
  EXPECT_GE(r->rollouts_completed, 4);
  EXPECT_EQ(thread.stats().searches_cancelled, 1u);
}

// The request's deadline is on the clock the thread was given: on virtual time the search keeps
// going, however much real time passes, until the caller moves the clock past the deadline.
TEST(PlannerThread, DeadlinesAreOnTheInjectedClock) {
  SimConfig sim;
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 2;
  o.max_rollouts = 1000000;
  lockfree::ManualClock clock(50 * lockfree::kNsPerSecond);
  PlannerThreadOptions to;
  to.clock = &clock;
  PlannerThread thread(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim,
                       ActionSpaceKind::kContinuous, o, to);
  PlanRequest req = make_request(sim, generated_task(sim, 36), 9);
  req.deadline_ns = clock.now_ns() + 1'000'000;  // 1 ms of virtual time
  thread.submit(req);
  // Three waves of real time: on a real clock a 1 ms deadline would have ended the search after
  // its first wave.
  const auto give_up = Clock::now() + std::chrono::seconds(60);
  const PlanResult* r = nullptr;
  while (Clock::now() < give_up) {
    r = thread.poll();
    if (r != nullptr && (r->final || r->rollouts_completed >= 3 * o.rollouts)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_NE(r, nullptr);
  ASSERT_FALSE(r->final) << "the search stopped before virtual time reached its deadline";
  EXPECT_EQ(r->published_ns, 50 * lockfree::kNsPerSecond);
  clock.advance(2'000'000);
  r = wait_final(thread, 9);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->stop, StopReason::kDeadline);
  EXPECT_TRUE(r->deadline_missed);  // published at virtual +2 ms, after the +1 ms deadline
  EXPECT_EQ(r->published_ns, 50 * lockfree::kNsPerSecond + 2'000'000);
  EXPECT_GE(r->rollouts_completed, 3 * o.rollouts);
  EXPECT_EQ(thread.stats().deadlines_missed, 1u);
}

TEST(PlannerThread, DestructorStopsARunningSearch) {
  SimConfig sim;
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 2;
  o.max_rollouts = 1000000;
  auto thread = std::make_unique<PlannerThread>(std::make_unique<heuristic::ScriptedHeuristic>(sim),
                                                sim, ActionSpaceKind::kContinuous, o);
  PlanRequest req = make_request(sim, generated_task(sim, 35), 1);
  // anytime: waves until stopped
  req.deadline_ns = lockfree::monotonic_now_ns() + 3600 * lockfree::kNsPerSecond;
  thread->submit(req);
  // The search is running: a best-so-far of request 1 has been published, no final result yet.
  const auto give_up = Clock::now() + std::chrono::seconds(60);
  const PlanResult* r = nullptr;
  while (Clock::now() < give_up) {
    r = thread->poll();
    if (r != nullptr) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_NE(r, nullptr) << "no best-so-far within 60 s: the search never ran";
  EXPECT_EQ(r->request_id, 1u);
  EXPECT_FALSE(r->final);
  EXPECT_EQ(r->stop, StopReason::kNone);
  const PlannerThreadStats s = thread->stats();
  EXPECT_EQ(s.searches_started, 1u);
  EXPECT_EQ(s.final_results_published, 0u);
  EXPECT_EQ(s.searches_cancelled, 0u);
  EXPECT_EQ(s.searches_stale, 0u);

  // Destroy it on another thread so that a destructor ignoring shutdown fails this test instead of
  // hanging it for the hour of the deadline. The bound is generous (a safety property: the
  // destructor stops the search at its next check and joins; not a speed claim).
  auto done = std::make_shared<std::promise<double>>();
  std::future<double> destroyed = done->get_future();
  std::thread destroyer([done, owned = std::move(thread)]() mutable {
    const auto start = Clock::now();
    owned.reset();  // cancels the running search and joins the planner thread
    done->set_value(std::chrono::duration<double>(Clock::now() - start).count());
  });
  if (destroyed.wait_for(std::chrono::seconds(5)) != std::future_status::ready) {
    destroyer.detach();
    FAIL() << "~PlannerThread did not return within 5 s of a running search";
  }
  destroyer.join();
  EXPECT_LT(destroyed.get(), 5.0);
}

TEST(PlannerThread, TheLastWaveIsListedWhateverTheSummariesCap) {
  // Six waves of 4 lanes, the last one cut to 2 roll-outs by the storage cap (22), summaries
  // capped at 6: the summaries stop at the cap, the last wave's roll-outs are all listed anyway
  // (a replay of a search whose last wave was cut short needs exactly those).
  SimConfig sim;
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 2;
  o.max_rollouts = 22;
  PlannerThreadOptions to;
  to.max_summaries = 6;
  PlannerThread thread(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim,
                       ActionSpaceKind::kContinuous, o, to);
  PlanRequest req = make_request(sim, generated_task(sim, 38), 5);
  req.deadline_ns = lockfree::monotonic_clock().now_ns() + 600LL * lockfree::kNsPerSecond;
  thread.submit(req);
  const PlanResult* r = wait_final(thread, 5);
  ASSERT_NE(r, nullptr);
  ASSERT_EQ(r->waves, 6);
  EXPECT_EQ(r->rollouts_completed + r->rollouts_truncated, 22);
  EXPECT_EQ(r->rollouts.size(), 6u) << "the summaries keep their cap";
  ASSERT_EQ(r->last_wave.size(), 2u);
  EXPECT_EQ(r->last_wave[0].index, 20);
  EXPECT_EQ(r->last_wave[1].index, 21);
  for (const PlanResult::LastWaveRollout& w : r->last_wave) {
    EXPECT_GE(w.length, 1);
    EXPECT_LE(w.length, o.horizon);
    EXPECT_FALSE(w.truncated);
  }
}

}  // namespace
}  // namespace rhp::sim::test
