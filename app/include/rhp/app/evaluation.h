#pragma once
// The evaluation harness behind `rhp eval`: N random tasks (seed S), each run to its end by an
// agent, in parallel over worker threads, summarised in the paper's terms.
//
// Under mpirun (process_group.h) the episodes split over the ranks: rank r of K runs the task
// positions p with p % K == r (the same tasks and seeds as one process), rank 0 gathers the
// records, puts them back in task order and every rank returns the same summary. Only its
// decision times and wall time differ from one process's.

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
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
  /// K disjoint task sets of `tasks` tasks each, run as one pool of K * tasks episodes: repeat r
  /// holds the task indices first_task_index + r * tasks + [0, tasks). Must be 1 with `replay`.
  int repeats = 1;
  int threads = 0;  ///< per process; 0: one per core (shared among this machine's ranks)
  /// If non-empty, these tasks are run instead of generated ones (`tasks` is ignored).
  std::vector<sim::Task> replay;
  std::string video_dir;  ///< empty: no videos
  bool progress = true;   ///< progress line with ETA on stderr (the primary process only)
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
  /// A dropped episode's cause, judged on its final state: whether the target fell, and how many
  /// objects left the table over an edge (centre outside the top) or tipped over on it (centre
  /// on the top but below its rest height by more than the drop depth).
  bool target_dropped = false;
  int objects_off_edge = 0;
  int objects_tipped = 0;
};

/// Episodes of one object count (target plus clutter).
struct ObjectCountSummary {
  int objects = 0;
  int tasks = 0;
  int successes = 0;
  double success_rate = 0.0;
  double mean_actions = 0.0;            ///< over successful episodes; 0 if none
  double action_efficiency_mean = 0.0;  ///< over successful episodes; 0 if none
};

/// Spread across K repeats (disjoint task sets of equal size): the mean and the SAMPLE standard
/// deviation (divisor K - 1) of each repeat's success rate and mean action efficiency. With K = 1
/// the standard deviations are 0 (undefined). A repeat without successes has efficiency mean 0.
struct RepeatSummary {
  int k = 1;
  double success_rate_mean = 0.0;
  double success_rate_std = 0.0;
  double action_efficiency_mean_mean = 0.0;
  double action_efficiency_mean_std = 0.0;
  std::vector<double> success_rates;            ///< per repeat, in repeat order
  std::vector<double> action_efficiency_means;  ///< per repeat, in repeat order
};

/// Summary over the pooled episodes. The action efficiency (objects / actions) is averaged over
/// successful episodes only; its std is the POPULATION standard deviation (divisor n) over them.
struct EvalSummary {
  std::string agent;
  std::string action_space;
  int tasks = 0;
  int successes = 0;
  int drops = 0;
  int drops_target = 0;    ///< drops in which the target fell
  int drops_off_edge = 0;  ///< drops in which some object left the table over an edge
  int drops_tipped = 0;    ///< drops in which some object tipped over on the table
  int timeouts = 0;
  double success_rate = 0.0;
  double success_rate_ci95_low = 0.0;  ///< Wilson score interval, z = 1.96
  double success_rate_ci95_high = 1.0;
  double action_efficiency_mean = 0.0;
  double action_efficiency_std = 0.0;
  double mean_actions = 0.0;          ///< over all episodes (failures count their actions)
  double mean_actions_success = 0.0;  ///< over successful episodes; 0 if none
  double decision_ms_p50 = 0.0;
  double decision_ms_p95 = 0.0;
  int clipped_actions = 0;
  double wall_s = 0.0;
  std::vector<ObjectCountSummary> by_objects;  ///< ascending object count, counts present only
  RepeatSummary repeats;
  std::vector<EpisodeRecord> episodes;

  [[nodiscard]] nlohmann::json to_json() const;
  /// Human-readable summary in the paper's terms.
  [[nodiscard]] std::string to_text() const;
};

/// Runs one episode of `task` with `agent`; records frames into `video` if given.
EpisodeRecord run_episode(const sim::Task& task, const sim::SimConfig& sim,
                          sim::ActionSpaceKind space, sim::Agent& agent, std::uint64_t seed,
                          const std::string& video_path = "");

/// Runs the episodes of `options` (over the ranks of process_group(), see above) and summarises
/// them; collective under mpirun. Throws std::invalid_argument for bad options, or what an episode
/// throws.
EvalSummary run_evaluation(const EvalOptions& options, const AgentFactory& make_agent);

/// Episode records as bytes for the exchange between processes (process_group.h): every field,
/// the task as its JSON text, the numbers as their raw bytes (exact between processes of one
/// byte order). decode_episode_records throws std::runtime_error for malformed bytes.
std::string encode_episode_records(const std::vector<EpisodeRecord>& records);
std::vector<EpisodeRecord> decode_episode_records(const std::string& bytes);

/// Summary statistics of a set of episode records. With `repeats` K > 1 the records are K
/// consecutive groups of equal size (repeat r = records [r * n / K, (r + 1) * n / K)); throws
/// std::invalid_argument if K < 1 or the count is not a multiple of K.
EvalSummary summarise(std::vector<EpisodeRecord> episodes, int repeats = 1);

/// Wilson score interval of a binomial proportion `successes` / `trials` at normal quantile z
/// (1.96: 95 %). Returns {0, 1} for no trials.
std::pair<double, double> wilson_interval(int successes, int trials, double z = 1.96);

/// Sample standard deviation (divisor n - 1) of values; 0 for fewer than two.
double sample_std(const std::vector<double>& values);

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
