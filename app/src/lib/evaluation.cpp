#include "rhp/app/evaluation.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "rhp/sim/task_generator.h"

namespace rhp::app {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string csv_quote(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

double percentile(std::vector<double> values, double pct) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::clamp(pct, 0.0, 100.0) / 100.0 * (values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const auto hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - lo) * (values[hi] - values[lo]);
}

EpisodeRecord run_episode(const sim::Task& task, const sim::SimConfig& sim,
                          sim::ActionSpaceKind space, sim::Agent& agent, std::uint64_t seed,
                          const std::string& video_path) {
  sim::Episode episode(task, sim, space);
  std::unique_ptr<sim::VideoRecorder> video;
  std::vector<cv::Mat> frames;  // one per action, for the contact sheet
  sim::Renderer renderer;
  auto caption = [&](const std::string& extra) {
    std::ostringstream out;
    out << "task " << task.index << "  action " << episode.actions_taken() << "  "
        << to_string(episode.outcome()) << extra;
    return out.str();
  };
  if (!video_path.empty()) {
    video = std::make_unique<sim::VideoRecorder>(video_path, renderer.config().pretty_size_px, 4.0);
    frames.push_back(renderer.render_pretty(episode.world().scene_state(), caption("")));
    video->add(frames.back(), 2);
  }
  EpisodeRecord record;
  record.task = task;
  record.objects = static_cast<int>(task.objects.size());
  const std::uint64_t episode_seed =
      sim::Rng::derive(seed, static_cast<std::uint64_t>(task.index)).next_u64();
  while (!episode.done()) {
    const sim::Decision decision = agent.decide(episode.world(), episode.action_space(),
                                                episode_seed, episode.actions_taken());
    record.decision_ms.push_back(decision.decision_ms);
    const sim::StepResult step = episode.step(decision.action);
    if (video) {
      frames.push_back(renderer.render_pretty(episode.world().scene_state(),
                                              caption("  " + to_string(step.executed))));
      video->add(frames.back());
    }
  }
  if (video) {
    const cv::Mat last = renderer.render_pretty(episode.world().scene_state(), caption(""));
    video->add(last, 4);
    video->close();
    frames.push_back(last);
    const std::string sheet = video_path.substr(0, video_path.rfind('.')) + ".png";
    if (!sim::write_contact_sheet(sheet, frames, 6, 200))
      throw std::runtime_error("cannot write contact sheet '" + sheet + "'");
  }
  record.outcome = episode.outcome();
  record.actions = episode.actions_taken();
  record.clipped_actions = episode.clipped_actions();
  record.total_reward = episode.total_reward();
  record.efficiency = record.outcome == sim::Outcome::kSuccess
                          ? sim::action_efficiency(record.objects, record.actions)
                          : 0.0;
  return record;
}

EvalSummary summarise(std::vector<EpisodeRecord> episodes) {
  EvalSummary s;
  s.tasks = static_cast<int>(episodes.size());
  std::vector<double> efficiencies;
  std::vector<double> decisions;
  double actions = 0.0;
  for (const EpisodeRecord& e : episodes) {
    if (e.outcome == sim::Outcome::kSuccess) {
      ++s.successes;
      efficiencies.push_back(e.efficiency);
    }
    if (e.outcome == sim::Outcome::kDropped) ++s.drops;
    if (e.outcome == sim::Outcome::kTimeout) ++s.timeouts;
    actions += e.actions;
    s.clipped_actions += e.clipped_actions;
    decisions.insert(decisions.end(), e.decision_ms.begin(), e.decision_ms.end());
  }
  if (s.tasks > 0) {
    s.success_rate = static_cast<double>(s.successes) / s.tasks;
    s.mean_actions = actions / s.tasks;
  }
  if (!efficiencies.empty()) {
    double sum = 0.0;
    for (double e : efficiencies) sum += e;
    s.action_efficiency_mean = sum / efficiencies.size();
    double var = 0.0;
    for (double e : efficiencies)
      var += (e - s.action_efficiency_mean) * (e - s.action_efficiency_mean);
    s.action_efficiency_std = std::sqrt(var / efficiencies.size());
  }
  s.decision_ms_p50 = percentile(decisions, 50.0);
  s.decision_ms_p95 = percentile(decisions, 95.0);
  s.episodes = std::move(episodes);
  return s;
}

std::vector<sim::Task> read_task_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open task file");
  std::vector<sim::Task> tasks;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    try {
      tasks.push_back(sim::task_from_json_text(line));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": " + e.what());
    }
  }
  if (tasks.empty()) throw std::runtime_error(path + ": holds no task");
  return tasks;
}

EvalSummary run_evaluation(const EvalOptions& original, const AgentFactory& make_agent) {
  EvalOptions options = original;
  if (!options.replay.empty()) options.tasks = static_cast<int>(options.replay.size());
  if (options.tasks < 1) throw std::invalid_argument("--tasks must be >= 1");
  sim::validate(options.sim);
  const sim::TaskGenerator generator(options.sim.task, options.sim.world);
  const int threads = std::max(
      1, std::min(options.tasks, options.threads > 0
                                     ? options.threads
                                     : static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<EpisodeRecord> records(static_cast<std::size_t>(options.tasks));
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::atomic<int> successes{0};
  std::mutex progress_mutex;
  std::string agent_name;
  std::exception_ptr failure;
  ProgressReporter progress("eval", options.tasks, options.progress);
  const double start = now_s();

  auto worker = [&]() {
    try {
      std::unique_ptr<sim::Agent> agent = make_agent();
      {
        std::lock_guard<std::mutex> lock(progress_mutex);
        agent_name = agent->name();
      }
      for (int i = next.fetch_add(1); i < options.tasks; i = next.fetch_add(1)) {
        const sim::Task task = options.replay.empty()
                                   ? generator.generate(options.seed, options.first_task_index + i)
                                   : options.replay[static_cast<std::size_t>(i)];
        const int index = task.index;
        std::string video;
        if (!options.video_dir.empty())
          video = options.video_dir + "/episode_" + std::to_string(index) + ".avi";
        records[static_cast<std::size_t>(i)] =
            run_episode(task, options.sim, options.space, *agent, options.seed, video);
        if (records[static_cast<std::size_t>(i)].outcome == sim::Outcome::kSuccess) ++successes;
        const int finished = ++done;
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress.update(finished, std::to_string(successes.load()) + " successes");
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      if (!failure) failure = std::current_exception();
      next.store(options.tasks);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  progress.finish(std::to_string(successes.load()) + " successes");

  EvalSummary summary = summarise(std::move(records));
  summary.agent = agent_name;
  summary.action_space = sim::to_string(options.space);
  summary.wall_s = now_s() - start;
  return summary;
}

nlohmann::json EvalSummary::to_json() const {
  return nlohmann::json{{"agent", agent},
                        {"action_space", action_space},
                        {"tasks", tasks},
                        {"successes", successes},
                        {"success_rate", success_rate},
                        {"action_efficiency_mean", action_efficiency_mean},
                        {"action_efficiency_std", action_efficiency_std},
                        {"mean_actions", mean_actions},
                        {"drops", drops},
                        {"timeouts", timeouts},
                        {"clipped_actions", clipped_actions},
                        {"decision_ms_p50", decision_ms_p50},
                        {"decision_ms_p95", decision_ms_p95},
                        {"wall_s", wall_s}};
}

std::string EvalSummary::to_text() const {
  std::ostringstream out;
  out << std::fixed << std::setprecision(3);
  out << agent << ", " << action_space << " actions, " << tasks << " tasks\n"
      << "  success rate       " << success_rate * 100.0 << " %  (" << successes << " successes, "
      << drops << " drops, " << timeouts << " timeouts)\n"
      << "  action efficiency  " << action_efficiency_mean << " +- " << action_efficiency_std
      << "  (objects / actions, over successes)\n"
      << "  mean actions       " << mean_actions << "\n"
      << "  decision time      p50 " << decision_ms_p50 << " ms, p95 " << decision_ms_p95 << " ms\n"
      << "  clipped actions    " << clipped_actions << "\n"
      << "  wall time          " << wall_s << " s\n";
  return out.str();
}

void write_episode_csv(const std::string& path, const std::vector<EpisodeRecord>& episodes) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write CSV file '" + path + "'");
  out << "index,task_json,outcome,actions,objects,efficiency,clipped_actions,total_reward\n";
  out << std::setprecision(17);
  for (const EpisodeRecord& e : episodes) {
    out << e.task.index << "," << csv_quote(sim::task_to_json_text(e.task)) << ","
        << sim::to_string(e.outcome) << "," << e.actions << "," << e.objects << "," << e.efficiency
        << "," << e.clipped_actions << "," << e.total_reward << "\n";
  }
  if (!out) throw std::runtime_error("error writing CSV file '" + path + "'");
}

ProgressReporter::ProgressReporter(std::string label, int total, bool enabled)
    : label_(std::move(label)),
      total_(total),
      enabled_(enabled),
      tty_(isatty(STDERR_FILENO) != 0),
      start_s_(now_s()) {}

void ProgressReporter::update(int done, const std::string& detail) {
  if (!enabled_ || total_ <= 0) return;
  const int decile = done * 10 / total_;
  if (!tty_ && decile == last_decile_) return;
  last_decile_ = decile;
  const double elapsed = now_s() - start_s_;
  const double eta = done > 0 ? elapsed / done * (total_ - done) : 0.0;
  std::fprintf(stderr, "%s[%s] %d/%d (%3.0f%%)  %s  elapsed %.0f s  ETA %.0f s%s", tty_ ? "\r" : "",
               label_.c_str(), done, total_, 100.0 * done / total_, detail.c_str(), elapsed, eta,
               tty_ ? "   " : "\n");
  std::fflush(stderr);
}

void ProgressReporter::finish(const std::string& detail) {
  if (!enabled_) return;
  std::fprintf(stderr, "%s[%s] done: %d items, %s, %.1f s\n", tty_ ? "\r" : "", label_.c_str(),
               total_, detail.c_str(), now_s() - start_s_);
}

}  // namespace rhp::app
