#pragma once
// The learned heuristic behind sim's Heuristic interface (torch-free header: the network lives
// behind a pointer), and the process-wide inference thread count.
//
// Threads. libtorch's intra-op thread count (at::set_num_threads) is process-global: every
// forward on any thread reads it when it starts. So the program owns it, not a heuristic: call
// set_inference_threads() once at start-up, before planner or training threads start, and never
// change it while inference runs. A planner with W workers each evaluating its own clone should
// use about cores / W threads (1 when W covers the cores); a single planner thread evaluating
// gathered batches can use all cores. Inference never changes the count itself.
//
// Determinism, stated exactly. For a fixed model, inputs, Rngs, intra-op thread count and forward
// mode, evaluate() gives bit-identical outputs, on every call and in every clone. Nothing more:
//  - ForwardMode::kBatched runs one forward for the whole call. Float results of a row may
//    differ in the last bits with the batch's size (kernels block and vectorise by batch), so
//    the row's sample and value may depend on which states were evaluated with it: the planner's
//    own batch mode (sim::BatchMode) then matters too.
//  - ForwardMode::kPerState runs one forward per state (batch size 1, one input buffer), so a
//    row depends only on its state and its Rng, as sim::Heuristic's contract asks, whatever the
//    batch; it costs the batching speed-up.
//  - Results at another thread count, on another CPU or another libtorch build may differ in the
//    last bits (and then a sample may differ).
// Sampling itself uses sim::Rng in double precision: given the network's floats it is portable.

#include <memory>
#include <string>

#include "rhp/heuristic/learned/model_info.h"
#include "rhp/sim/heuristic.h"

namespace rhp::heuristic {

struct Model;
class InferenceEngine;

/// Sets the process-global intra-op thread count of libtorch (>= 1; throws
/// std::invalid_argument otherwise). See the thread contract above.
void set_inference_threads(int threads);
/// The process-global intra-op thread count in effect now.
int inference_threads();

/// Sets the inference thread count for a scope and restores the previous one when the scope ends
/// (also on a throw): e.g. 1 while worker threads each run their own network. The contract above
/// holds: no inference may run while the count changes.
class ScopedInferenceThreads {
 public:
  explicit ScopedInferenceThreads(int threads);
  ~ScopedInferenceThreads();
  ScopedInferenceThreads(const ScopedInferenceThreads&) = delete;
  ScopedInferenceThreads& operator=(const ScopedInferenceThreads&) = delete;

 private:
  int previous_;
};

enum class ForwardMode { kBatched, kPerState };
const char* to_string(ForwardMode mode);
/// "batched" or "per-state"; throws std::invalid_argument otherwise.
ForwardMode parse_forward_mode(const std::string& text);

struct LearnedHeuristicOptions {
  ForwardMode forward = ForwardMode::kBatched;
  /// The policy's mode instead of a sample: the Gaussian's mean, the most likely primitive
  /// (for evaluating the policy alone). The Rngs are not drawn from.
  bool greedy = false;
  /// Sampling temperature (> 0): the policy's std times it, its logits divided by it (see
  /// sample_policy); 1 samples the trained policy itself. Roll-outs of a planner may want more
  /// spread than the policy alone.
  double temperature = 1.0;
};

class LearnedHeuristic final : public sim::Heuristic {
 public:
  /// Loads `model_path` and checks it against `running` (throws ModelFileError,
  /// ModelMismatchError).
  LearnedHeuristic(const std::string& model_path, const ModelRequirements& running,
                   const LearnedHeuristicOptions& options = {});
  /// Uses a deep copy of `model` (training code evaluating its current network).
  explicit LearnedHeuristic(const Model& model, const LearnedHeuristicOptions& options = {});
  ~LearnedHeuristic() override;
  LearnedHeuristic(const LearnedHeuristic&) = delete;
  LearnedHeuristic& operator=(const LearnedHeuristic&) = delete;

  std::string name() const override { return "learned"; }
  /// Samples: continuous, raw = centre + half_range (mean + std z) with z ~ N(0, 1) from
  /// rngs[i] (four normal() draws, dx dy dyaw jaw), log_prob its density in raw units; discrete,
  /// a primitive by inverse CDF of one rngs[i].uniform() draw, log_prob its log-probability.
  /// Values in reward units. Throws std::invalid_argument if `space` is not the model's kind or
  /// size, or if states and rngs differ in length.
  void evaluate(const std::vector<const sim::SceneState*>& states, const sim::ActionSpace& space,
                const std::vector<sim::Rng*>& rngs,
                std::vector<sim::HeuristicOutput>& out) override;
  /// A deep copy (own weights and buffers) for another thread.
  std::unique_ptr<sim::Heuristic> clone() const override;

  [[nodiscard]] const ModelInfo& info() const;
  [[nodiscard]] const LearnedHeuristicOptions& options() const { return options_; }

 private:
  LearnedHeuristic(std::unique_ptr<InferenceEngine> engine, const LearnedHeuristicOptions& options);
  std::unique_ptr<InferenceEngine> engine_;
  LearnedHeuristicOptions options_;
};

}  // namespace rhp::heuristic
