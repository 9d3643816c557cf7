// RHP planner benchmarks. Every comparison is measured side by side, interleaved in one run
// (these are shared machines: read the ratios and medians, not lone times).
//
//  BM_DecisionLatency/threads  a default search (N=8, H=4, scripted heuristic): p50/p95 ms over
//                              roots from 12 tasks at several points of their episodes
//  BM_LearnedDecisionLatency/threads/discrete
//                              the same search with the shipped learned heuristic
//                              (heuristic/models, RHP_MODEL_DIR) beside the scripted one,
//                              interleaved on the same roots and seeds: p50/p95 ms of each,
//                              and the medians of physics and heuristic time (summed over
//                              workers) and of simulated actions per decision
//  BM_ThreadScaling            roll-outs/s with 2 worker threads against 1, interleaved
//  BM_PlannerOverhead          planner time against replaying the same actions on a bare World
//  BM_Batching/threads         lockstep batching against one query per step, with a stand-in
//                              heuristic that costs like a small CNN: 0.3 ms + 0.6 ms x batch of
//                              thread CPU time (0.9 ms at batch 1); with 2 threads also
//                              per-worker batches against one gathered batch per step
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "rhp/heuristic/default_models.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/model_info.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/planner.h"
#include "rhp/sim/task_generator.h"

namespace {

using namespace rhp;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

struct Root {
  sim::Task task;
  sim::WorldSnapshot snapshot;
  int actions_taken = 0;
};

/// Roots to plan from: 12 tasks, at decisions 0, 3 and 6 of an episode driven by the policy.
const std::vector<Root>& roots(sim::ActionSpaceKind kind) {
  static std::vector<Root> by_kind[2];
  std::vector<Root>& out = by_kind[kind == sim::ActionSpaceKind::kDiscrete ? 1 : 0];
  if (!out.empty()) return out;
  const sim::SimConfig cfg;
  const sim::TaskGenerator generator(cfg.task, cfg.world);
  heuristic::ScriptedHeuristic policy(cfg);
  for (int i = 0; i < 12; ++i) {
    const sim::Task task = generator.generate(3, i);
    sim::Episode episode(task, cfg, kind);
    sim::Rng rng(static_cast<std::uint64_t>(i));
    std::vector<sim::HeuristicOutput> outputs;
    for (int step = 0; step <= 6 && !episode.done(); ++step) {
      if (step % 3 == 0) out.push_back({task, episode.world().snapshot(), episode.actions_taken()});
      const sim::SceneState s = episode.world().scene_state();
      policy.evaluate({&s}, episode.action_space(), {&rng}, outputs);
      episode.step(outputs[0].sample.action);
    }
  }
  return out;
}

const sim::SearchResult& plan(sim::Planner& planner, const Root& root,
                              const sim::ActionSpace& space, std::uint64_t seed, int rollouts) {
  sim::SearchRoot r{&root.task, &root.snapshot, root.actions_taken, seed};
  return planner.search(r, space, sim::TerminationCondition::rollout_limit(rollouts));
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double rank = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(rank);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (rank - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

std::unique_ptr<sim::Planner> make_planner(std::unique_ptr<sim::Heuristic> h, int threads,
                                           sim::BatchMode batch = sim::BatchMode::kPerWorker) {
  sim::PlannerOptions o;
  o.threads = threads;
  o.batch = batch;
  return std::make_unique<sim::Planner>(std::move(h), sim::SimConfig{}, o);
}

void BM_DecisionLatency(benchmark::State& state) {
  const sim::SimConfig cfg;
  const auto kind =
      state.range(1) == 0 ? sim::ActionSpaceKind::kContinuous : sim::ActionSpaceKind::kDiscrete;
  const auto space = sim::make_action_space(kind, cfg.actions);
  auto planner = make_planner(std::make_unique<heuristic::ScriptedHeuristic>(cfg),
                              static_cast<int>(state.range(0)));
  const std::vector<Root>& rs = roots(kind);
  std::vector<double> ms;
  std::size_t i = 0;
  for (auto _ : state) {
    const Root& root = rs[i % rs.size()];
    const auto t0 = Clock::now();
    const sim::SearchResult& r = plan(*planner, root, *space, i, 8);
    ms.push_back(ms_since(t0));
    benchmark::DoNotOptimize(r.score);
    ++i;
  }
  state.counters["p50_ms"] = percentile(ms, 50.0);
  state.counters["p95_ms"] = percentile(ms, 95.0);
  state.counters["max_ms"] = percentile(ms, 100.0);
}
BENCHMARK(BM_DecisionLatency)
    ->ArgNames({"threads", "discrete"})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({1, 1})
    ->Args({2, 1})
    ->Iterations(144)
    ->Unit(benchmark::kMillisecond);

void BM_LearnedDecisionLatency(benchmark::State& state) {
  const sim::SimConfig cfg;
  const auto kind =
      state.range(1) == 0 ? sim::ActionSpaceKind::kContinuous : sim::ActionSpaceKind::kDiscrete;
  const auto space = sim::make_action_space(kind, cfg.actions);
  const int threads = static_cast<int>(state.range(0));
  const std::string model = heuristic::default_model_path(kind);
  std::unique_ptr<sim::Heuristic> learned;
  try {
    learned = std::make_unique<heuristic::LearnedHeuristic>(
        model, heuristic::requirements_for(*space, heuristic::ImageSpec{}));
  } catch (const std::exception& e) {
    state.SkipWithError(("the shipped model cannot be used: " + std::string(e.what())).c_str());
    for (auto _ : state) {
    }
    return;
  }
  heuristic::set_inference_threads(1);  // as rhp eval and rhpd: one libtorch thread per worker
  auto with_learned = make_planner(std::move(learned), threads);
  auto with_scripted = make_planner(std::make_unique<heuristic::ScriptedHeuristic>(cfg), threads);
  const std::vector<Root>& rs = roots(kind);
  std::vector<double> learned_ms;
  std::vector<double> scripted_ms;
  // Where a decision's time goes (summed over workers, ms): physics and heuristic queries.
  std::vector<double> learned_physics_ms, learned_heuristic_ms, learned_actions;
  std::vector<double> scripted_physics_ms, scripted_actions;
  std::size_t i = 0;
  for (auto _ : state) {
    const Root& root = rs[i % rs.size()];
    auto t0 = Clock::now();
    const sim::SearchResult& l = plan(*with_learned, root, *space, i, 8);
    learned_ms.push_back(ms_since(t0));
    learned_physics_ms.push_back(l.physics_ms);
    learned_heuristic_ms.push_back(l.heuristic_ms);
    learned_actions.push_back(l.actions_simulated);
    t0 = Clock::now();
    const sim::SearchResult& s = plan(*with_scripted, root, *space, i, 8);
    scripted_ms.push_back(ms_since(t0));
    scripted_physics_ms.push_back(s.physics_ms);
    scripted_actions.push_back(s.actions_simulated);
    ++i;
  }
  state.counters["learned_physics_p50_ms"] = percentile(learned_physics_ms, 50.0);
  state.counters["learned_heuristic_p50_ms"] = percentile(learned_heuristic_ms, 50.0);
  state.counters["learned_actions_p50"] = percentile(learned_actions, 50.0);
  state.counters["scripted_physics_p50_ms"] = percentile(scripted_physics_ms, 50.0);
  state.counters["scripted_actions_p50"] = percentile(scripted_actions, 50.0);
  state.counters["learned_p50_ms"] = percentile(learned_ms, 50.0);
  state.counters["learned_p95_ms"] = percentile(learned_ms, 95.0);
  state.counters["scripted_p50_ms"] = percentile(scripted_ms, 50.0);
  state.counters["scripted_p95_ms"] = percentile(scripted_ms, 95.0);
  state.counters["learned_over_scripted_p50"] =
      percentile(learned_ms, 50.0) / percentile(scripted_ms, 50.0);
}
BENCHMARK(BM_LearnedDecisionLatency)
    ->ArgNames({"threads", "discrete"})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Args({1, 0})
    ->Iterations(72)
    ->Unit(benchmark::kMillisecond);

void BM_ThreadScaling(benchmark::State& state) {
  const sim::SimConfig cfg;
  const auto space = sim::make_action_space(sim::ActionSpaceKind::kContinuous, cfg.actions);
  auto one = make_planner(std::make_unique<heuristic::ScriptedHeuristic>(cfg), 1);
  auto two = make_planner(std::make_unique<heuristic::ScriptedHeuristic>(cfg), 2);
  const std::vector<Root>& rs = roots(sim::ActionSpaceKind::kContinuous);
  std::vector<double> ratio;
  double ms1 = 0.0;
  double ms2 = 0.0;
  double rollouts = 0.0;
  std::size_t i = 0;
  for (auto _ : state) {
    const Root& root = rs[i % rs.size()];
    // Same root, same seed, same 32 roll-outs (4 waves): identical work for both.
    auto t0 = Clock::now();
    const int n1 = plan(*one, root, *space, i, 32).rollouts_completed;
    const double a = ms_since(t0);
    t0 = Clock::now();
    const int n2 = plan(*two, root, *space, i, 32).rollouts_completed;
    const double b = ms_since(t0);
    if (n1 != n2) state.SkipWithError("thread counts completed different roll-outs");
    ms1 += a;
    ms2 += b;
    rollouts += n1;
    ratio.push_back(a / b);
    ++i;
  }
  state.counters["rollouts_per_s_1t"] = rollouts / (ms1 / 1000.0);
  state.counters["rollouts_per_s_2t"] = rollouts / (ms2 / 1000.0);
  state.counters["speedup_total"] = ms1 / ms2;
  state.counters["speedup_median"] = percentile(ratio, 50.0);
}
BENCHMARK(BM_ThreadScaling)->Iterations(72)->Unit(benchmark::kMillisecond);

void BM_PlannerOverhead(benchmark::State& state) {
  const sim::SimConfig cfg;
  const auto space = sim::make_action_space(sim::ActionSpaceKind::kContinuous, cfg.actions);
  auto planner = make_planner(std::make_unique<heuristic::ScriptedHeuristic>(cfg), 1);
  const std::vector<Root>& rs = roots(sim::ActionSpaceKind::kContinuous);
  std::unique_ptr<sim::World> raw;
  const sim::Task* raw_task = nullptr;
  double planner_ms = 0.0;
  double raw_ms = 0.0;
  std::vector<double> ratio;
  std::size_t i = 0;
  for (auto _ : state) {
    const Root& root = rs[i % rs.size()];
    auto t0 = Clock::now();
    const sim::SearchResult& r = plan(*planner, root, *space, i, 8);
    const double p = ms_since(t0);
    if (raw_task == nullptr || !(*raw_task == root.task)) {
      raw = std::make_unique<sim::World>(root.task, cfg.world);  // the planner builds its too
      raw_task = &root.task;
    }
    // The raw simulation of the same work: restore the root, execute each roll-out's actions.
    t0 = Clock::now();
    for (const sim::RolloutRecord& rec : r.rollouts) {
      raw->restore(root.snapshot);
      for (const sim::Action& a : rec.actions) raw->execute(a);
    }
    const double s = ms_since(t0);
    planner_ms += p;
    raw_ms += s;
    ratio.push_back(p / s);
    ++i;
  }
  state.counters["planner_ms_mean"] = planner_ms / static_cast<double>(i);
  state.counters["raw_sim_ms_mean"] = raw_ms / static_cast<double>(i);
  state.counters["ratio_total"] = planner_ms / raw_ms;
  state.counters["ratio_median"] = percentile(ratio, 50.0);
}
BENCHMARK(BM_PlannerOverhead)->Iterations(72)->Unit(benchmark::kMillisecond);

/// The scripted policy plus CPU busy-work costing 0.3 ms + 0.6 ms per row of thread CPU time
/// per call: the cost shape of a small CNN (about 0.9 ms at batch 1, 0.6 ms per image batched).
class CnnCostHeuristic final : public sim::Heuristic {
 public:
  explicit CnnCostHeuristic(const sim::SimConfig& cfg) : inner_(cfg), cfg_(cfg) {}
  std::string name() const override { return "cnn-cost"; }
  void evaluate(const std::vector<const sim::SceneState*>& states, const sim::ActionSpace& space,
                const std::vector<sim::Rng*>& rngs,
                std::vector<sim::HeuristicOutput>& out) override {
    busy_ms(0.3 + 0.6 * static_cast<double>(states.size()));
    inner_.evaluate(states, space, rngs, out);
  }
  std::unique_ptr<sim::Heuristic> clone() const override {
    return std::make_unique<CnnCostHeuristic>(cfg_);
  }

 private:
  static double thread_cpu_ms() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
  }
  void busy_ms(double ms) {
    const double end = thread_cpu_ms() + ms;
    while (thread_cpu_ms() < end) {
      for (int k = 0; k < 200; ++k) sink_ = sink_ * 1.0000001 + 1e-9;
    }
    benchmark::DoNotOptimize(sink_);
  }
  heuristic::ScriptedHeuristic inner_;
  sim::SimConfig cfg_;
  double sink_ = 1.0;
};

void BM_Batching(benchmark::State& state) {
  const sim::SimConfig cfg;
  const int threads = static_cast<int>(state.range(0));
  const auto space = sim::make_action_space(sim::ActionSpaceKind::kContinuous, cfg.actions);
  auto unbatched =
      make_planner(std::make_unique<CnnCostHeuristic>(cfg), threads, sim::BatchMode::kUnbatched);
  auto per_worker =
      make_planner(std::make_unique<CnnCostHeuristic>(cfg), threads, sim::BatchMode::kPerWorker);
  auto gathered =
      make_planner(std::make_unique<CnnCostHeuristic>(cfg), threads, sim::BatchMode::kGathered);
  const std::vector<Root>& rs = roots(sim::ActionSpaceKind::kContinuous);
  std::vector<double> u_ms;
  std::vector<double> w_ms;
  std::vector<double> g_ms;
  double calls_u = 0.0;
  double calls_w = 0.0;
  std::size_t i = 0;
  for (auto _ : state) {
    const Root& root = rs[i % rs.size()];
    auto t0 = Clock::now();
    calls_u += plan(*unbatched, root, *space, i, 8).heuristic_calls;
    u_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    calls_w += plan(*per_worker, root, *space, i, 8).heuristic_calls;
    w_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    (void)plan(*gathered, root, *space, i, 8);
    g_ms.push_back(ms_since(t0));
    ++i;
  }
  const double u = percentile(u_ms, 50.0);
  const double w = percentile(w_ms, 50.0);
  const double g = percentile(g_ms, 50.0);
  state.counters["unbatched_p50_ms"] = u;
  state.counters["per_worker_p50_ms"] = w;
  state.counters["gathered_p50_ms"] = g;
  state.counters["unbatched_over_per_worker"] = u / w;
  state.counters["gathered_over_per_worker"] = g / w;
  state.counters["calls_unbatched"] = calls_u / static_cast<double>(i);
  state.counters["calls_per_worker"] = calls_w / static_cast<double>(i);
}
BENCHMARK(BM_Batching)
    ->ArgNames({"threads"})
    ->Arg(1)
    ->Arg(2)
    ->Iterations(36)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
