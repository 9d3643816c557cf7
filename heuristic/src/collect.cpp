#include "rhp/heuristic/collect.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <thread>

#include "rhp/sim/execution.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::heuristic {
namespace {

// Streams of a collection, apart from evaluation's: the perturbation of a task's world and the
// RRT's own draws.
constexpr std::uint64_t kPerturbStream = 0x636f6c6c70ULL;  // "collp"
constexpr std::uint64_t kSearchStream = 0x636f6c6c73ULL;   // "colls"

double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = q * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

nlohmann::json rrt_json(const RrtConfig& c) {
  return {{"max_expansions", c.max_expansions},
          {"time_limit_s", c.time_limit_s},
          {"goal_bias", c.goal_bias},
          {"goal_candidates", c.goal_candidates},
          {"random_candidates", c.random_candidates},
          {"goal_revisit_penalty", c.goal_revisit_penalty},
          {"target_weight", c.target_weight},
          {"tool_weight", c.tool_weight},
          {"yaw_weight_m_per_rad", c.yaw_weight_m_per_rad},
          {"min_state_change_m", c.min_state_change_m},
          {"min_state_change_rad", c.min_state_change_rad},
          {"sample_edge_margin_m", c.sample_edge_margin_m},
          {"edge_check_margin_m", c.edge_check_margin_m}};
}

nlohmann::json failures_json(const std::vector<CollectFailure>& failures) {
  nlohmann::json out = nlohmann::json::array();
  for (const CollectFailure& f : failures) out.push_back({{"index", f.index}, {"error", f.error}});
  return out;
}

/// Writes `j` to `path` through `path + ".part"` renamed into place: a reader (or a resumed
/// collection) never sees half a file.
void write_json_atomically(const std::string& path, const nlohmann::json& j) {
  const std::string temporary = path + ".part";
  {
    std::ofstream out(temporary);
    out << j.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + temporary + "'");
  }
  std::filesystem::rename(temporary, path);
}

/// What identifies a directory's teacher: the demonstrator and, for RHP, the settings that
/// shape its records (roll-outs, horizon, view, guide, whether failed episodes keep steps). RRT
/// limits only change how often a task is solved, not what a record means, so a resumed RRT
/// collection may change them.
nlohmann::json teacher_json(const CollectOptions& o) {
  nlohmann::json j = {{"demonstrator", to_string(o.demonstrator)}};
  if (o.demonstrator == Demonstrator::kRhp)
    j["rhp"] = {{"rollouts", o.rhp.rollouts},
                {"horizon", o.rhp.horizon},
                {"view", to_string(o.rhp.view)},
                {"heuristic", o.rhp_heuristic_name},
                {"failed_episodes", o.keep_failed_episodes ? "kept" : "dropped"}};
  return j;
}

std::string teacher_text(const nlohmann::json& teacher) {
  std::string text = "'" + teacher.value("demonstrator", std::string("?")) + "' demonstrator";
  if (teacher.contains("rhp")) text += " (" + teacher["rhp"].dump() + ")";
  return text;
}

/// One teacher per directory. The marker file `demonstrator.json` is written before the first
/// shard, so that a run interrupted before its summary still names its teacher. Directories
/// from before the marker: their summary names the demonstrator, and records without either
/// are RRT's (the only demonstrator then). Throws std::invalid_argument, naming both teachers,
/// if the directory's teacher is not this collection's; nothing is written then.
void check_and_mark_demonstrator(const CollectOptions& o, const std::string& summary_path,
                                 bool write_marker) {
  const std::filesystem::path marker = std::filesystem::path(o.out_dir) / "demonstrator.json";
  const nlohmann::json wanted = teacher_json(o);
  auto refuse = [&o, &wanted](const nlohmann::json& found, const std::string& source) {
    throw std::invalid_argument("collect: '" + o.out_dir + "' holds demonstrations of the " +
                                teacher_text(found) + " (" + source + "), not of the " +
                                teacher_text(wanted) + ": use another directory");
  };
  if (std::filesystem::exists(marker)) {
    std::ifstream in(marker);
    const nlohmann::json found = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (!found.is_object() || !found.contains("demonstrator") || !found["demonstrator"].is_string())
      throw std::invalid_argument("collect: '" + marker.string() +
                                  "' is not a demonstrator marker (a JSON object with a "
                                  "\"demonstrator\" string)");
    if (found != wanted) refuse(found, marker.filename().string());
    return;
  }
  nlohmann::json found;
  std::string source;
  if (std::filesystem::exists(summary_path)) {
    std::ifstream in(summary_path);
    const nlohmann::json previous = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    found = {{"demonstrator", previous.is_object() && previous.contains("demonstrator") &&
                                      previous["demonstrator"].is_string()
                                  ? previous["demonstrator"].get<std::string>()
                                  : std::string("rrt")}};
    if (previous.is_object() && previous.contains("rhp")) {
      found["rhp"] = previous["rhp"];
      // Summaries from before failed episodes were kept: they were dropped.
      if (found["rhp"].is_object() && !found["rhp"].contains("failed_episodes"))
        found["rhp"]["failed_episodes"] = "dropped";
    }
    source = "collect_summary.json";
  } else if (!list_demo_files(o.out_dir).empty()) {
    found = {{"demonstrator", "rrt"}};
    source = "records without a marker";
  }
  if (!found.is_null() && found != wanted) refuse(found, source);
  if (write_marker) write_json_atomically(marker.string(), wanted);
}

}  // namespace

const char* to_string(Demonstrator demonstrator) {
  return demonstrator == Demonstrator::kRhp ? "rhp" : "rrt";
}

Demonstrator parse_demonstrator(const std::string& text) {
  if (text == "rrt") return Demonstrator::kRrt;
  if (text == "rhp") return Demonstrator::kRhp;
  throw std::invalid_argument("demonstrator '" + text + "' is neither 'rrt' nor 'rhp'");
}

std::string shard_file_name(std::uint64_t seed, int first, int last) {
  char name[96];
  std::snprintf(name, sizeof name, "demos_%llu_%07d_%07d.rhpdemo",
                static_cast<unsigned long long>(seed), first, last);
  return name;
}

sim::Task collection_task(const sim::SimConfig& sim, std::uint64_t seed, int index) {
  const sim::TaskGenerator generator(sim.task, sim.world);
  const sim::Task nominal = generator.generate(seed, index);
  if (sim.execution.mode != sim::ExecutionMode::kPerturbed) return nominal;
  sim::Rng rng = sim::Rng::derive(seed ^ kPerturbStream, static_cast<std::uint64_t>(index));
  return sim::perturb_task(nominal, sim.execution, rng);
}

DemoFileInfo demo_file_info(const sim::SimConfig& sim, sim::ActionSpaceKind space) {
  DemoFileInfo info;
  info.action_space = space;
  info.primitive_count = space == sim::ActionSpaceKind::kDiscrete
                             ? sim::make_action_space(space, sim.actions)->primitive_count()
                             : 0;
  info.discount = sim.reward.discount;
  return info;
}

std::vector<Demonstration> read_demo_directory(const std::string& directory,
                                               const DemoFileInfo& expected) {
  std::vector<Demonstration> out;
  for (const std::string& file : list_demo_files(directory)) {
    std::vector<Demonstration> demos = read_demo_file(file, expected);
    for (Demonstration& d : demos) out.push_back(std::move(d));
  }
  return out;
}

CollectSummary run_collection(const CollectOptions& o, const CollectProgress& progress) {
  validate(o.rrt);
  validate(o.rhp);
  if (o.tasks < 1) throw std::invalid_argument("collect: tasks must be >= 1");
  if (o.first_task < 0) throw std::invalid_argument("collect: first task must be >= 0");
  if (o.shard_size < 1) throw std::invalid_argument("collect: shard size must be >= 1");
  if (o.out_dir.empty()) throw std::invalid_argument("collect: no output directory");
  const CollectPartition& partition = o.partition;
  if (partition.parts < 1 || partition.part < 0 || partition.part >= partition.parts)
    throw std::invalid_argument("collect: process " + std::to_string(partition.part) + " of " +
                                std::to_string(partition.parts));
  const bool shared = partition.parts > 1;
  if (shared && (!partition.barrier || !partition.exchange))
    throw std::invalid_argument("collect: a shared collection needs its barrier and exchange");
  sim::validate(o.sim);
  std::filesystem::create_directories(o.out_dir);
  const DemoFileInfo info = demo_file_info(o.sim, o.space);
  const std::string summary_path =
      (std::filesystem::path(o.out_dir) / "collect_summary.json").string();
  check_and_mark_demonstrator(o, summary_path, partition.write_summary);

  // What the directory already holds: per task index of this seed, its record's statistics.
  struct TaskStats {
    bool solved = false;
    double planning_s = 0.0;
    int steps = 0;
    int expansions = 0;
  };
  std::map<int, TaskStats> known;
  auto remember = [&known, &o](const Demonstration& d) {
    if (d.task_seed != o.seed) return;
    known[d.task_index] = {d.solved, d.planning_s, static_cast<int>(d.steps.size()), d.expansions};
  };
  for (const std::string& file : list_demo_files(o.out_dir))
    for (const Demonstration& d : read_demo_file(file, info)) remember(d);

  std::vector<int> pending;
  for (int i = o.first_task; i < o.first_task + o.tasks; ++i)
    if (known.count(i) == 0) pending.push_back(i);

  // Shards: consecutive chunks of the pending tasks.
  struct Shard {
    std::vector<int> indices;
    std::vector<Demonstration> demos;
    std::vector<bool> present;  ///< the task's search ran (no exception)
    int remaining = 0;
  };
  std::vector<Shard> shards;
  std::vector<std::size_t> shard_of(pending.size());
  for (std::size_t k = 0; k < pending.size(); ++k) {
    if (k % static_cast<std::size_t>(o.shard_size) == 0) shards.emplace_back();
    shards.back().indices.push_back(pending[k]);
    shard_of[k] = shards.size() - 1;
  }
  for (Shard& s : shards) {
    s.demos.resize(s.indices.size());
    s.present.assign(s.indices.size(), false);
    s.remaining = static_cast<int>(s.indices.size());
  }
  // This process's share: the positions in `pending` of the shards s with s % parts == part.
  std::vector<std::size_t> mine;
  for (std::size_t k = 0; k < pending.size(); ++k)
    if (shard_of[k] % static_cast<std::size_t>(partition.parts) ==
        static_cast<std::size_t>(partition.part))
      mine.push_back(k);
  if (shared) partition.barrier();  // every process has scanned the directory: shards may appear

  CollectSummary summary;
  const double start = now_s();
  if (progress) progress(0, static_cast<int>(mine.size()), 0);
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::exception_ptr failure;
  int done = 0;
  int solved_this_run = 0;
  const int hardware = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  const int threads =
      std::max(1, std::min(o.threads > 0 ? o.threads : hardware, static_cast<int>(mine.size())));
  CollectRunResults results;  // this process's
  auto worker = [&]() {
    try {
      for (std::size_t m = next++; m < mine.size(); m = next++) {
        const std::size_t k = mine[m];
        const int index = pending[k];
        Demonstration d;
        d.task_seed = o.seed;
        d.task_index = index;
        std::string error;
        try {
          const std::uint64_t search_seed =
              sim::Rng::derive(o.seed ^ kSearchStream, static_cast<std::uint64_t>(index))
                  .next_u64();
          // The observing teacher gets the nominal task and runs its own perturbed world; the
          // others plan in the collection's world of the task.
          const bool observing =
              o.demonstrator == Demonstrator::kRhp && o.rhp.view == TeacherView::kObserved;
          d.task = observing ? sim::TaskGenerator(o.sim.task, o.sim.world).generate(o.seed, index)
                             : collection_task(o.sim, o.seed, index);
          if (o.demonstrator == Demonstrator::kRhp) {
            RhpDemoResult r =
                demonstrate_by_rhp(d.task, o.sim, o.space, o.rhp, search_seed, o.rhp_heuristic);
            d.task = std::move(r.executed_task);
            d.solved = r.solved;
            d.expansions = r.rollouts;
            d.planning_s = r.wall_s;
            if (r.solved || o.keep_failed_episodes) {
              d.steps = std::move(r.steps);
              d.final_state = r.final_state;
            }
          } else {
            RrtResult r = solve_rrt(d.task, o.sim, o.space, o.rrt, search_seed);
            d.solved = r.solved;
            d.expansions = r.stats.expansions;
            d.planning_s = r.stats.wall_s;
            if (r.solved) {  // an unsolved search has no executed path
              d.steps = std::move(r.steps);
              d.final_state = r.final_state;
            }
          }
          if (!d.solved && d.steps.empty()) {  // no episode kept: the start state
            const sim::World start_world(d.task, o.sim.world);
            d.final_state = start_world.scene_state();
          }
        } catch (const std::exception& e) {
          // A task that cannot be built or simulated (e.g. a geometry library error) is
          // reported and left out of its shard; a resumed collection tries it again.
          error = e.what();
        }
        std::lock_guard<std::mutex> lock(mutex);
        Shard& shard = shards[shard_of[k]];
        const auto slot = static_cast<std::size_t>(
            std::find(shard.indices.begin(), shard.indices.end(), index) - shard.indices.begin());
        if (error.empty()) {
          remember(d);
          results.tasks.push_back(
              {index, d.solved, d.planning_s, static_cast<int>(d.steps.size()), d.expansions});
          if (d.solved) ++solved_this_run;
          shard.demos[slot] = std::move(d);
          shard.present[slot] = true;
        } else {
          results.failures.push_back({index, error});
        }
        if (--shard.remaining == 0) {
          std::vector<Demonstration> records;
          for (std::size_t i = 0; i < shard.demos.size(); ++i)
            if (shard.present[i]) records.push_back(std::move(shard.demos[i]));
          const std::string name =
              shard_file_name(o.seed, shard.indices.front(), shard.indices.back());
          write_demo_file((std::filesystem::path(o.out_dir) / name).string(), info, records);
          results.files.push_back(name);
          shard.demos.clear();
          shard.demos.shrink_to_fit();
        }
        ++done;
        if (progress) progress(done, static_cast<int>(mine.size()), solved_this_run);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      next.store(mine.size());
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads && !mine.empty(); ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  if (shared) {
    // The other processes' tasks join this one's for the summary; names order the shard files.
    results = partition.exchange(results);
    for (const CollectTaskResult& t : results.tasks)
      known[t.index] = {t.solved, t.planning_s, t.steps, t.expansions};
    std::sort(results.files.begin(), results.files.end());
  }
  summary.files = std::move(results.files);
  summary.failures = std::move(results.failures);

  std::sort(summary.failures.begin(), summary.failures.end(),
            [](const CollectFailure& a, const CollectFailure& b) { return a.index < b.index; });
  summary.wall_s = now_s() - start;
  summary.tasks_this_run = static_cast<int>(pending.size());
  summary.skipped = o.tasks - summary.tasks_this_run;
  std::vector<double> times;
  std::vector<double> steps;
  std::vector<double> expansions;
  for (int i = o.first_task; i < o.first_task + o.tasks; ++i) {
    const auto it = known.find(i);
    if (it == known.end()) continue;
    ++summary.tasks;
    times.push_back(it->second.planning_s);
    expansions.push_back(it->second.expansions);
    if (it->second.solved) {
      ++summary.solved;
      steps.push_back(it->second.steps);
      summary.demo_steps_total += it->second.steps;
    }
  }
  summary.solve_rate = summary.tasks > 0 ? static_cast<double>(summary.solved) / summary.tasks : 0;
  summary.median_task_s = quantile(times, 0.5);
  summary.p95_task_s = quantile(times, 0.95);
  summary.median_demo_steps = quantile(steps, 0.5);
  summary.mean_demo_steps =
      steps.empty() ? 0.0 : static_cast<double>(summary.demo_steps_total) / steps.size();
  summary.median_expansions = quantile(expansions, 0.5);
  summary.tasks_per_minute =
      summary.wall_s > 0.0 ? 60.0 * summary.tasks_this_run / summary.wall_s : 0.0;

  nlohmann::json j = {{"action_space", sim::to_string(o.space)},
                      {"seed", o.seed},
                      {"first_task", o.first_task},
                      {"tasks", summary.tasks},
                      {"solved", summary.solved},
                      {"solve_rate", summary.solve_rate},
                      {"median_task_s", summary.median_task_s},
                      {"p95_task_s", summary.p95_task_s},
                      {"median_demo_steps", summary.median_demo_steps},
                      {"mean_demo_steps", summary.mean_demo_steps},
                      {"demo_steps_total", summary.demo_steps_total},
                      {"median_expansions", summary.median_expansions},
                      {"tasks_this_run", summary.tasks_this_run},
                      {"skipped", summary.skipped},
                      {"wall_s_this_run", summary.wall_s},
                      {"tasks_per_minute_this_run", summary.tasks_per_minute},
                      {"threads", threads},
                      {"failed_tasks", failures_json(summary.failures)},
                      {"task_profile", sim::to_string(o.sim.task.profile)},
                      {"execution", sim::to_string(o.sim.execution.mode)},
                      {"demonstrator", to_string(o.demonstrator)}};
  if (o.demonstrator == Demonstrator::kRhp) {
    j["rhp"] = teacher_json(o)["rhp"];
  } else {
    j["rrt"] = rrt_json(o.rrt);
  }
  if (partition.write_summary) write_json_atomically(summary_path, j);
  return summary;
}

}  // namespace rhp::heuristic
