#pragma once
// (includes libtorch) Batched, gradient-free inference: scene states in, the policy's
// distribution parameters and values out, and sampling of actions from them with sim::Rng.
// The thread and determinism contracts are in learned_heuristic.h.

#include <memory>
#include <vector>

#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/network.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {

/// Network inputs of a batch: images [B, C, S, S] and normalised state features [B, F] (F = 0
/// when the network does not use them), float32, contiguous: views of the first B rows of the
/// storage tensors, which keep the largest batch seen so that smaller batches reuse them.
struct EncodedBatch {
  torch::Tensor images;
  torch::Tensor features;
  torch::Tensor image_storage;
  torch::Tensor feature_storage;
};

/// Renders and normalises `states` for `info`'s network into `out`, allocating only when the
/// batch is larger than any before or the shapes changed.
void encode_states(const std::vector<const sim::SceneState*>& states, const ModelInfo& info,
                   EncodedBatch& out);
EncodedBatch encode_states(const std::vector<const sim::SceneState*>& states,
                           const ModelInfo& info);

/// One inference call's outputs, float32, contiguous, row i for states[i]. Continuous: mean
/// [B, D] (normalised units) and log_std [D]; discrete: logits [B, K]. value [B] in reward units.
struct InferenceResult {
  torch::Tensor mean;
  torch::Tensor log_std;
  torch::Tensor logits;
  torch::Tensor value;
  int rows = 0;
  int intra_op_threads = 0;  ///< inference_threads() during this call's forward
};

/// Owns a deep copy of a model in evaluation mode and its input buffers. Runs the network under
/// c10::InferenceMode (no autograd graph, no version counters). One thread at a time per
/// engine; clone() for another thread.
class InferenceEngine {
 public:
  InferenceEngine(const Model& model, ForwardMode mode);
  ~InferenceEngine();
  InferenceEngine(const InferenceEngine&) = delete;
  InferenceEngine& operator=(const InferenceEngine&) = delete;

  /// The result stays valid until the next run() on this engine.
  const InferenceResult& run(const std::vector<const sim::SceneState*>& states);
  [[nodiscard]] std::unique_ptr<InferenceEngine> clone() const;
  [[nodiscard]] const ModelInfo& info() const { return model_.info; }
  [[nodiscard]] ForwardMode mode() const { return mode_; }

 private:
  Model model_;
  ForwardMode mode_;
  EncodedBatch batch_;
  EncodedBatch single_;
  InferenceResult result_;
};

/// Row `row`'s action from `result`, drawn with `rng` as LearnedHeuristic::evaluate documents
/// (greedy: the mode, no draws). `space` must be the model's kind (the caller checks).
/// `temperature` > 0 widens (> 1) or narrows (< 1) the distribution drawn from: the Gaussian's
/// std times it, the logits divided by it; log_prob is that of the distribution drawn from, so
/// 1 is the policy itself.
sim::PolicySample sample_policy(const InferenceResult& result, int row, const ModelInfo& info,
                                const sim::ActionSpace& space, sim::Rng& rng, bool greedy,
                                double temperature = 1.0);

}  // namespace rhp::heuristic
