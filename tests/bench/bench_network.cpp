// Learned-heuristic benchmarks: the default CNN+DNN on CPU against the scripted heuristic,
// measured side by side, interleaved in one run (shared machines: read medians and ratios).
//
//  BM_HeuristicCall  medians (us) per call, batch 1 and 8, intra-op threads 1 and 2
//                    (BM_HeuristicCallRetainedMemory: the same with glibc keeping freed memory):
//                      forward_b<B>_t<T>   the network alone on encoded inputs (InferenceMode)
//                      learned_b<B>_t<T>   LearnedHeuristic::evaluate: render, features, forward,
//                                          sampling
//                      scripted_b<B>       ScriptedHeuristic::evaluate
//                    A default RHP decision queries N x H = 32 states: 4 calls of batch 8 when
//                    the planner gathers them.
//  BM_Encode         rendering the abstract image and features of one state (us)
#include <benchmark/benchmark.h>
#include <c10/core/InferenceMode.h>
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"
#include "task_scene.h"

namespace {

using namespace rhp;
using Clock = std::chrono::steady_clock;

double us_since(Clock::time_point t) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// Eight scenes from generated tasks, gripper at its initial pose.
std::vector<sim::SceneState> scenes() {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  std::vector<sim::SceneState> out;
  for (int i = 0; i < 8; ++i) {
    const sim::Task task = generator.generate(5, i);
    out.push_back(test_support::scene_of_task(task));
  }
  return out;
}

void measure_heuristic_calls(benchmark::State& state) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(sim::ActionSpaceKind::kContinuous, config.actions);
  heuristic::Model model =
      heuristic::make_model(heuristic::make_model_info(*space, heuristic::ImageSpec{}), 1);
  heuristic::InferenceEngine engine(model, heuristic::ForwardMode::kBatched);
  heuristic::LearnedHeuristic learned(model);
  heuristic::ScriptedHeuristic scripted(config);
  const std::vector<sim::SceneState> states = scenes();
  std::vector<const sim::SceneState*> all;
  for (const sim::SceneState& s : states) all.push_back(&s);
  const std::vector<const sim::SceneState*> one = {all[0]};
  std::vector<sim::Rng> rngs(8, sim::Rng(3));
  std::vector<sim::Rng*> rng_all;
  for (sim::Rng& r : rngs) rng_all.push_back(&r);
  const std::vector<sim::Rng*> rng_one = {rng_all[0]};
  const heuristic::EncodedBatch batch8 = heuristic::encode_states(all, model.info);
  const heuristic::EncodedBatch batch1 = heuristic::encode_states(one, model.info);
  const int previous_threads = heuristic::inference_threads();

  std::vector<double> times[2][2][2];  // [threads - 1][batch 8?][0 forward, 1 learned]
  std::vector<double> scripted_times[2];
  std::vector<sim::HeuristicOutput> out;
  auto forward = [&](const heuristic::EncodedBatch& b) {
    c10::InferenceMode guard;
    const heuristic::NetworkOutput o = model.net->forward(b.images, b.features);
    benchmark::DoNotOptimize(o.value.data_ptr<float>());
  };
  for (auto _ : state) {
    for (int threads : {1, 2}) {
      heuristic::set_inference_threads(threads);
      forward(batch8);  // after a thread-count change, the first parallel region resizes the team
      for (int b8 = 0; b8 < 2; ++b8) {
        auto t0 = Clock::now();
        forward(b8 ? batch8 : batch1);
        times[threads - 1][b8][0].push_back(us_since(t0));
        t0 = Clock::now();
        learned.evaluate(b8 ? all : one, *space, b8 ? rng_all : rng_one, out);
        times[threads - 1][b8][1].push_back(us_since(t0));
      }
    }
    for (int b8 = 0; b8 < 2; ++b8) {
      const auto t0 = Clock::now();
      scripted.evaluate(b8 ? all : one, *space, b8 ? rng_all : rng_one, out);
      scripted_times[b8].push_back(us_since(t0));
    }
  }
  heuristic::set_inference_threads(previous_threads);
  for (int t = 0; t < 2; ++t) {
    for (int b8 = 0; b8 < 2; ++b8) {
      const std::string suffix =
          std::string("_b") + (b8 ? "8" : "1") + "_t" + std::to_string(t + 1);
      state.counters["forward" + suffix] = median(times[t][b8][0]);
      state.counters["learned" + suffix] = median(times[t][b8][1]);
    }
  }
  state.counters["scripted_b1"] = median(scripted_times[0]);
  state.counters["scripted_b8"] = median(scripted_times[1]);
}
void BM_HeuristicCall(benchmark::State& state) {
  measure_heuristic_calls(state);
}
BENCHMARK(BM_HeuristicCall)->Iterations(300)->Unit(benchmark::kMillisecond);

/// The same with freed memory kept in the process (glibc: no trimming of the heap top, no mmap
/// for blocks up to 32 MiB), as a real-time process configures its allocator: each forward
/// allocates and frees its intermediate tensors, and a page fault costs many microseconds on
/// these virtual machines. One-way (mallopt cannot be undone), so it runs after the default.
void BM_HeuristicCallRetainedMemory(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  measure_heuristic_calls(state);
}
BENCHMARK(BM_HeuristicCallRetainedMemory)->Iterations(300)->Unit(benchmark::kMillisecond);

void BM_Encode(benchmark::State& state) {
  const heuristic::ImageSpec spec;
  const std::vector<sim::SceneState> states = scenes();
  std::vector<float> image(static_cast<std::size_t>(spec.element_count()));
  std::vector<float> features(static_cast<std::size_t>(heuristic::state_feature_count()));
  std::size_t i = 0;
  for (auto _ : state) {
    const sim::SceneState& s = states[i++ % states.size()];
    heuristic::render_image(s, spec, image.data());
    heuristic::state_features(s, spec, features.data());
    benchmark::DoNotOptimize(image.data());
  }
}
BENCHMARK(BM_Encode)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
