#pragma once
// The evaluation harness behind `rhp eval`: N random tasks (seed S), each run to its end by an
// agent, in parallel over worker threads, summarised in the paper's terms.

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rhp/sim/agent.h"
#include "rhp/sim/config.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/renderer.h"

namespace rhp::app {

/// Builds a fresh agent for one worker thread.
using AgentFactory = std::function<std::unique_ptr<sim::Agent>()>;

struct EvalOptions {
  sim::SimConfig sim;
  sim::ActionSpaceKind space = sim::ActionSpaceKind::kContinuous;
  int tasks = 100;
  std::uint64_t seed = 1;
  int first_task_index = 0;
  int threads = 0;  ///< 0: one per core
  /// If non-empty, these tasks are run instead of generated ones (`tasks` is ignored).
  std::vector<sim::Task> replay;
  std::string video_dir;  ///< empty: no videos
  bool progress = true;   ///< progress line with ETA on stderr
};

struct EpisodeRecord {
  sim::Task task;
  sim::Outcome outcome = sim::Outcome::kRunning;
  int actions = 0;
  int objects = 0;
  double efficiency = 0.0;  ///< objects / actions on success, 0 otherwise
  int clipped_actions = 0;
  double total_reward = 0.0;
  std::vector<double> decision_ms;
};

struct EvalSummary {
  std::string agent;
  std::string action_space;
  int tasks = 0;
  int successes = 0;
  int drops = 0;
  int timeouts = 0;
  double success_rate = 0.0;
  double action_efficiency_mean = 0.0;
  double action_efficiency_std = 0.0;
  double mean_actions = 0.0;
  double decision_ms_p50 = 0.0;
  double decision_ms_p95 = 0.0;
  int clipped_actions = 0;
  double wall_s = 0.0;
  std::vector<EpisodeRecord> episodes;

  [[nodiscard]] nlohmann::json to_json() const;
  /// Human-readable summary in the paper's terms.
  [[nodiscard]] std::string to_text() const;
};

/// Runs one episode of `task` with `agent`; records frames into `video` if given.
EpisodeRecord run_episode(const sim::Task& task, const sim::SimConfig& sim,
                          sim::ActionSpaceKind space, sim::Agent& agent, std::uint64_t seed,
                          const std::string& video_path = "");

EvalSummary run_evaluation(const EvalOptions& options, const AgentFactory& make_agent);

/// Summary statistics of a set of episode records.
EvalSummary summarise(std::vector<EpisodeRecord> episodes);

/// Per-episode CSV: index, task JSON, outcome, actions, objects, efficiency, clipped, reward.
void write_episode_csv(const std::string& path, const std::vector<EpisodeRecord>& episodes);

/// Reads tasks to replay: one task JSON object per line (blank lines and lines starting with '#'
/// are skipped). Throws std::runtime_error naming the file and line of a malformed task.
std::vector<sim::Task> read_task_file(const std::string& path);

/// Percentile (0..100) of values by linear interpolation; 0 for an empty set.
double percentile(std::vector<double> values, double pct);

/// Progress line with rate and ETA, rewritten in place on a terminal, one line per 10% otherwise.
class ProgressReporter {
 public:
  ProgressReporter(std::string label, int total, bool enabled);
  void update(int done, const std::string& detail);
  void finish(const std::string& detail);

 private:
  std::string label_;
  int total_;
  bool enabled_;
  bool tty_;
  int last_decile_ = -1;
  double start_s_;
};

}  // namespace rhp::app
