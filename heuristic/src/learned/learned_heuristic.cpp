#include "rhp/heuristic/learned/learned_heuristic.h"

#include <ATen/Parallel.h>

#include <stdexcept>

#include "rhp/heuristic/learned/inference.h"
#include "rhp/heuristic/learned/model_file.h"

namespace rhp::heuristic {

void set_inference_threads(int threads) {
  if (threads < 1)
    throw std::invalid_argument("inference threads: " + std::to_string(threads) +
                                " is not a positive count");
  at::set_num_threads(threads);
}

int inference_threads() {
  return at::get_num_threads();
}

ScopedInferenceThreads::ScopedInferenceThreads(int threads) : previous_(inference_threads()) {
  set_inference_threads(threads);
}

ScopedInferenceThreads::~ScopedInferenceThreads() {
  set_inference_threads(previous_);
}

const char* to_string(ForwardMode mode) {
  return mode == ForwardMode::kBatched ? "batched" : "per-state";
}

ForwardMode parse_forward_mode(const std::string& text) {
  if (text == "batched") return ForwardMode::kBatched;
  if (text == "per-state") return ForwardMode::kPerState;
  throw std::invalid_argument("forward mode '" + text + "' is not one of: batched, per-state");
}

LearnedHeuristic::LearnedHeuristic(std::unique_ptr<InferenceEngine> engine,
                                   const LearnedHeuristicOptions& options)
    : engine_(std::move(engine)), options_(options) {}

LearnedHeuristic::LearnedHeuristic(const std::string& model_path, const ModelRequirements& running,
                                   const LearnedHeuristicOptions& options)
    : LearnedHeuristic(
          std::make_unique<InferenceEngine>(load_model(model_path, running), options.forward),
          options) {}

LearnedHeuristic::LearnedHeuristic(const Model& model, const LearnedHeuristicOptions& options)
    : LearnedHeuristic(std::make_unique<InferenceEngine>(model, options.forward), options) {}

LearnedHeuristic::~LearnedHeuristic() = default;

const ModelInfo& LearnedHeuristic::info() const {
  return engine_->info();
}

void LearnedHeuristic::evaluate(const std::vector<const sim::SceneState*>& states,
                                const sim::ActionSpace& space, const std::vector<sim::Rng*>& rngs,
                                std::vector<sim::HeuristicOutput>& out) {
  const ModelInfo& info = engine_->info();
  if (space.kind() != info.action_space)
    throw std::invalid_argument(std::string("learned heuristic: the model's action space is ") +
                                to_string(info.action_space) + ", asked for " +
                                to_string(space.kind()));
  if (space.kind() == sim::ActionSpaceKind::kDiscrete && space.primitive_count() != info.action_dim)
    throw std::invalid_argument("learned heuristic: the model has " +
                                std::to_string(info.action_dim) + " primitives, the space " +
                                std::to_string(space.primitive_count()));
  if (rngs.size() != states.size())
    throw std::invalid_argument("learned heuristic: " + std::to_string(states.size()) +
                                " states but " + std::to_string(rngs.size()) + " Rngs");
  const InferenceResult& result = engine_->run(states);
  out.resize(states.size());
  const float* values = result.value.data_ptr<float>();
  for (std::size_t i = 0; i < states.size(); ++i) {
    out[i].sample = sample_policy(result, static_cast<int>(i), info, space, *rngs[i],
                                  options_.greedy, options_.temperature);
    out[i].value = static_cast<double>(values[i]);
  }
}

std::unique_ptr<sim::Heuristic> LearnedHeuristic::clone() const {
  return std::unique_ptr<sim::Heuristic>(new LearnedHeuristic(engine_->clone(), options_));
}

}  // namespace rhp::heuristic
