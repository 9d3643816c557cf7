#include "rhp/app/evaluation.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>

#include "rhp/app/process_group.h"
#include "rhp/scene/judgement.h"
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
  const std::uint64_t episode_seed =
      sim::Rng::derive(seed, static_cast<std::uint64_t>(task.index)).next_u64();
  sim::Episode episode(task, sim, space, episode_seed);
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
  while (!episode.done()) {
    const sim::Decision decision = agent.decide(episode.observe(), episode.action_space(),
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
  if (record.outcome == sim::Outcome::kDropped) {
    const sim::SceneState final_state = episode.world().scene_state();
    const double drop_depth = episode.config().world.drop_depth;
    for (std::size_t i = 0; i < final_state.objects.size(); ++i) {
      const sim::SceneObject& o = final_state.objects[i];
      if (!scene::object_dropped(final_state, static_cast<int>(i), drop_depth)) continue;
      if (o.is_target) record.target_dropped = true;
      if (scene::outside_table(o.x, o.y, final_state.table_size_x, final_state.table_size_y)) {
        ++record.objects_off_edge;
      } else {
        ++record.objects_tipped;
      }
    }
  }
  record.efficiency = record.outcome == sim::Outcome::kSuccess
                          ? sim::action_efficiency(record.objects, record.actions)
                          : 0.0;
  return record;
}

std::pair<double, double> wilson_interval(int successes, int trials, double z) {
  if (trials <= 0) return {0.0, 1.0};
  const double n = trials;
  const double p = static_cast<double>(successes) / n;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / n;
  const double centre = (p + z2 / (2.0 * n)) / denom;
  const double half = z * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom;
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

namespace {

double mean_of(const std::vector<double>& values) {
  if (values.empty()) return 0.0;
  double sum = 0.0;
  for (double v : values) sum += v;
  return sum / values.size();
}

}  // namespace

double sample_std(const std::vector<double>& values) {
  if (values.size() < 2) return 0.0;
  const double mean = mean_of(values);
  double var = 0.0;
  for (double v : values) var += (v - mean) * (v - mean);
  return std::sqrt(var / (values.size() - 1));
}

namespace {

/// Success rate and mean efficiency (over successes; 0 if none) of records [begin, end).
std::pair<double, double> rate_and_efficiency(std::vector<EpisodeRecord>::const_iterator begin,
                                              std::vector<EpisodeRecord>::const_iterator end) {
  int n = 0;
  std::vector<double> efficiencies;
  for (auto it = begin; it != end; ++it, ++n)
    if (it->outcome == sim::Outcome::kSuccess) efficiencies.push_back(it->efficiency);
  return {n > 0 ? static_cast<double>(efficiencies.size()) / n : 0.0, mean_of(efficiencies)};
}

}  // namespace

EvalSummary summarise(std::vector<EpisodeRecord> episodes, int repeats) {
  if (repeats < 1) throw std::invalid_argument("repeats must be >= 1");
  if (episodes.size() % static_cast<std::size_t>(repeats) != 0)
    throw std::invalid_argument(std::to_string(episodes.size()) + " episodes do not split into " +
                                std::to_string(repeats) + " repeats of equal size");
  EvalSummary s;
  s.tasks = static_cast<int>(episodes.size());
  std::vector<double> efficiencies;
  std::vector<double> decisions;
  double actions = 0.0;
  double success_actions = 0.0;
  for (const EpisodeRecord& e : episodes) {
    if (e.outcome == sim::Outcome::kSuccess) {
      ++s.successes;
      efficiencies.push_back(e.efficiency);
      success_actions += e.actions;
    }
    if (e.outcome == sim::Outcome::kDropped) {
      ++s.drops;
      s.drops_target += e.target_dropped ? 1 : 0;
      s.drops_off_edge += e.objects_off_edge > 0 ? 1 : 0;
      s.drops_tipped += e.objects_tipped > 0 ? 1 : 0;
    }
    if (e.outcome == sim::Outcome::kTimeout) ++s.timeouts;
    actions += e.actions;
    s.clipped_actions += e.clipped_actions;
    decisions.insert(decisions.end(), e.decision_ms.begin(), e.decision_ms.end());
  }
  if (s.tasks > 0) {
    s.success_rate = static_cast<double>(s.successes) / s.tasks;
    s.mean_actions = actions / s.tasks;
  }
  std::tie(s.success_rate_ci95_low, s.success_rate_ci95_high) =
      wilson_interval(s.successes, s.tasks);
  if (!efficiencies.empty()) {
    s.mean_actions_success = success_actions / efficiencies.size();
    s.action_efficiency_mean = mean_of(efficiencies);
    double var = 0.0;
    for (double e : efficiencies)
      var += (e - s.action_efficiency_mean) * (e - s.action_efficiency_mean);
    s.action_efficiency_std = std::sqrt(var / efficiencies.size());  // population std
  }
  s.decision_ms_p50 = percentile(decisions, 50.0);
  s.decision_ms_p95 = percentile(decisions, 95.0);

  std::map<int, std::vector<const EpisodeRecord*>> by_objects;
  for (const EpisodeRecord& e : episodes) by_objects[e.objects].push_back(&e);
  for (const auto& [objects, group] : by_objects) {
    ObjectCountSummary g;
    g.objects = objects;
    g.tasks = static_cast<int>(group.size());
    double group_actions = 0.0;
    double group_efficiency = 0.0;
    for (const EpisodeRecord* e : group) {
      if (e->outcome != sim::Outcome::kSuccess) continue;
      ++g.successes;
      group_actions += e->actions;
      group_efficiency += e->efficiency;
    }
    g.success_rate = static_cast<double>(g.successes) / g.tasks;
    if (g.successes > 0) {
      g.mean_actions = group_actions / g.successes;
      g.action_efficiency_mean = group_efficiency / g.successes;
    }
    s.by_objects.push_back(g);
  }

  s.repeats.k = repeats;
  const std::size_t per_repeat = episodes.size() / static_cast<std::size_t>(repeats);
  for (int r = 0; r < repeats; ++r) {
    const auto begin = episodes.cbegin() + static_cast<std::ptrdiff_t>(r * per_repeat);
    const auto [rate, efficiency] =
        rate_and_efficiency(begin, begin + static_cast<std::ptrdiff_t>(per_repeat));
    s.repeats.success_rates.push_back(rate);
    s.repeats.action_efficiency_means.push_back(efficiency);
  }
  s.repeats.success_rate_mean = mean_of(s.repeats.success_rates);
  s.repeats.success_rate_std = sample_std(s.repeats.success_rates);
  s.repeats.action_efficiency_mean_mean = mean_of(s.repeats.action_efficiency_means);
  s.repeats.action_efficiency_mean_std = sample_std(s.repeats.action_efficiency_means);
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

std::string encode_episode_records(const std::vector<EpisodeRecord>& records) {
  ByteWriter out;
  out.put<std::uint64_t>(records.size());
  for (const EpisodeRecord& r : records) {
    out.put_string(sim::task_to_json_text(r.task));
    out.put<std::int32_t>(static_cast<std::int32_t>(r.outcome));
    out.put<std::int32_t>(r.actions);
    out.put<std::int32_t>(r.objects);
    out.put<double>(r.efficiency);
    out.put<std::int32_t>(r.clipped_actions);
    out.put<double>(r.total_reward);
    out.put_vector(r.decision_ms);
    out.put<std::uint8_t>(r.target_dropped ? 1 : 0);
    out.put<std::int32_t>(r.objects_off_edge);
    out.put<std::int32_t>(r.objects_tipped);
  }
  return out.bytes();
}

std::vector<EpisodeRecord> decode_episode_records(const std::string& bytes) {
  ByteReader in(bytes);
  std::vector<EpisodeRecord> records(in.get<std::uint64_t>());
  for (EpisodeRecord& r : records) {
    try {
      r.task = sim::task_from_json_text(in.get_string());
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("episode record exchange: bad task: ") + e.what());
    }
    r.outcome = in.get_enum(sim::Outcome::kRunning, sim::Outcome::kTimeout,
                            "episode record exchange: bad outcome");
    r.actions = in.get<std::int32_t>();
    r.objects = in.get<std::int32_t>();
    r.efficiency = in.get<double>();
    r.clipped_actions = in.get<std::int32_t>();
    r.total_reward = in.get<double>();
    r.decision_ms = in.get_vector<double>();
    r.target_dropped = in.get<std::uint8_t>() != 0;
    r.objects_off_edge = in.get<std::int32_t>();
    r.objects_tipped = in.get<std::int32_t>();
  }
  if (!in.at_end()) throw std::runtime_error("episode record exchange: trailing bytes");
  return records;
}

EvalSummary run_evaluation(const EvalOptions& original, const AgentFactory& make_agent) {
  EvalOptions options = original;
  if (!options.replay.empty()) options.tasks = static_cast<int>(options.replay.size());
  if (options.tasks < 1) throw std::invalid_argument("--tasks must be >= 1");
  if (options.repeats < 1) throw std::invalid_argument("--repeats must be >= 1");
  if (!options.replay.empty() && options.repeats != 1)
    throw std::invalid_argument("--repeats must be 1 when replaying a task file");
  options.tasks *= options.repeats;  // repeat r: indices first + r * original.tasks + [0, tasks)
  sim::validate(options.sim);
  const sim::TaskGenerator generator(options.sim.task, options.sim.world);
  ProcessGroup& group = process_group();
  // This process's task positions: p % size == rank (position 0, so some task, on the primary).
  std::vector<int> positions;
  for (int p = group.rank(); p < options.tasks; p += group.size()) positions.push_back(p);
  const int share = static_cast<int>(positions.size());
  const int threads =
      std::max(1, std::min(share, threads_per_process(std::max(0, options.threads))));
  std::vector<EpisodeRecord> records(positions.size());
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::atomic<int> successes{0};
  std::mutex progress_mutex;
  std::string agent_name;
  std::exception_ptr failure;
  ProgressReporter progress(group.size() > 1 ? "eval, rank 0's share" : "eval", share,
                            options.progress && group.primary());
  const double start = now_s();

  auto worker = [&]() {
    try {
      std::unique_ptr<sim::Agent> agent = make_agent();
      {
        std::lock_guard<std::mutex> lock(progress_mutex);
        agent_name = agent->name();
      }
      for (int k = next.fetch_add(1); k < share; k = next.fetch_add(1)) {
        const int i = positions[static_cast<std::size_t>(k)];
        const sim::Task task = options.replay.empty()
                                   ? generator.generate(options.seed, options.first_task_index + i)
                                   : options.replay[static_cast<std::size_t>(i)];
        const int index = task.index;
        std::string video;
        if (!options.video_dir.empty())
          video = options.video_dir + "/episode_" + std::to_string(index) + ".avi";
        records[static_cast<std::size_t>(k)] =
            run_episode(task, options.sim, options.space, *agent, options.seed, video);
        if (records[static_cast<std::size_t>(k)].outcome == sim::Outcome::kSuccess) ++successes;
        const int finished = ++done;
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress.update(finished, std::to_string(successes.load()) + " successes");
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      if (!failure) failure = std::current_exception();
      next.store(share);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  progress.finish(std::to_string(successes.load()) + " successes");

  double wall_s = now_s() - start;
  if (group.size() > 1) {
    // Rank r's k-th record is position r + k * size; the primary interleaves them back into task
    // order and sends every rank the whole set with its agent name and wall time.
    const std::vector<std::string> shares = group.gather(encode_episode_records(records));
    std::string whole;
    if (group.primary()) {
      std::vector<EpisodeRecord> ordered(static_cast<std::size_t>(options.tasks));
      std::size_t received = 0;
      for (std::size_t r = 0; r < shares.size(); ++r) {
        std::vector<EpisodeRecord> part = decode_episode_records(shares[r]);
        for (std::size_t k = 0; k < part.size(); ++k) {
          const std::size_t position = r + k * shares.size();
          if (position >= ordered.size())
            throw std::runtime_error("eval: rank " + std::to_string(r) + " sent " +
                                     std::to_string(part.size()) + " records, too many");
          ordered[position] = std::move(part[k]);
        }
        received += part.size();
      }
      if (received != ordered.size())
        throw std::runtime_error("eval: the ranks sent " + std::to_string(received) +
                                 " records of " + std::to_string(ordered.size()) + " tasks");
      wall_s = now_s() - start;
      ByteWriter out;
      out.put_string(agent_name);
      out.put<double>(wall_s);
      out.put_string(encode_episode_records(ordered));
      whole = out.bytes();
      records = std::move(ordered);
    }
    const std::string all = group.broadcast(whole);
    if (!group.primary()) {  // the primary has the whole set already
      ByteReader in(all);
      agent_name = in.get_string();
      wall_s = in.get<double>();
      records = decode_episode_records(in.get_string());
    }
  }

  EvalSummary summary = summarise(std::move(records), options.repeats);
  summary.agent = agent_name;
  summary.action_space = sim::to_string(options.space);
  summary.wall_s = wall_s;
  return summary;
}

nlohmann::json EvalSummary::to_json() const {
  nlohmann::json groups = nlohmann::json::array();
  for (const ObjectCountSummary& g : by_objects)
    groups.push_back({{"objects", g.objects},
                      {"tasks", g.tasks},
                      {"successes", g.successes},
                      {"success_rate", g.success_rate},
                      {"mean_actions", g.mean_actions},
                      {"action_efficiency_mean", g.action_efficiency_mean}});
  return nlohmann::json{
      {"agent", agent},
      {"action_space", action_space},
      {"tasks", tasks},
      {"successes", successes},
      {"success_rate", success_rate},
      {"success_rate_ci95", {success_rate_ci95_low, success_rate_ci95_high}},
      {"action_efficiency_mean", action_efficiency_mean},
      {"action_efficiency_std", action_efficiency_std},
      {"mean_actions", mean_actions},
      {"mean_actions_success", mean_actions_success},
      {"drops", drops},
      {"drop_causes",
       {{"target", drops_target}, {"off_edge", drops_off_edge}, {"tipped", drops_tipped}}},
      {"timeouts", timeouts},
      {"clipped_actions", clipped_actions},
      {"decision_ms_p50", decision_ms_p50},
      {"decision_ms_p95", decision_ms_p95},
      {"wall_s", wall_s},
      {"by_objects", groups},
      {"repeats",
       {{"k", repeats.k},
        {"tasks_per_repeat", tasks / repeats.k},  // summarise() guarantees k >= 1
        {"success_rate_mean", repeats.success_rate_mean},
        {"success_rate_std", repeats.success_rate_std},
        {"action_efficiency_mean_mean", repeats.action_efficiency_mean_mean},
        {"action_efficiency_mean_std", repeats.action_efficiency_mean_std},
        {"success_rates", repeats.success_rates},
        {"action_efficiency_means", repeats.action_efficiency_means}}}};
}

std::string EvalSummary::to_text() const {
  std::ostringstream out;
  out << std::fixed << std::setprecision(3);
  out << agent << ", " << action_space << " actions, " << tasks << " tasks\n"
      << "  success rate       " << success_rate * 100.0 << " %  (95% CI "
      << success_rate_ci95_low * 100.0 << " - " << success_rate_ci95_high * 100.0 << " %, Wilson; "
      << successes << " successes, " << drops << " drops, " << timeouts << " timeouts)\n"
      << (drops > 0 ? "  drops              " + std::to_string(drops) + ": the target in " +
                          std::to_string(drops_target) + ", over an edge in " +
                          std::to_string(drops_off_edge) + ", tipped over in " +
                          std::to_string(drops_tipped) + "\n"
                    : std::string())
      << "  action efficiency  " << action_efficiency_mean << " +- " << action_efficiency_std
      << "  (objects / actions, mean +- population std over successes)\n"
      << "  mean actions       " << mean_actions << " over all episodes, " << mean_actions_success
      << " over successes\n";
  if (repeats.k > 1) {
    out << "  over " << repeats.k << " repeats of " << tasks / repeats.k
        << " tasks (mean +- sample std across repeats)\n"
        << "    success rate     " << repeats.success_rate_mean * 100.0 << " +- "
        << repeats.success_rate_std * 100.0 << " %\n"
        << "    efficiency mean  " << repeats.action_efficiency_mean_mean << " +- "
        << repeats.action_efficiency_mean_std << "\n";
  }
  if (!by_objects.empty()) {
    out << "  by object count    objects  tasks  success %  actions (successes)  efficiency\n";
    for (const ObjectCountSummary& g : by_objects) {
      out << "                     " << std::setw(7) << g.objects << std::setw(7) << g.tasks
          << std::setw(11) << g.success_rate * 100.0;
      if (g.successes > 0)
        out << std::setw(21) << g.mean_actions << std::setw(12) << g.action_efficiency_mean << "\n";
      else
        out << std::setw(21) << "-" << std::setw(12) << "-"
            << "\n";
    }
  }
  out << "  decision time      p50 " << decision_ms_p50 << " ms, p95 " << decision_ms_p95 << " ms\n"
      << "  clipped actions    " << clipped_actions << "\n"
      << "  wall time          " << wall_s << " s\n";
  return out.str();
}

void write_episode_csv(const std::string& path, const std::vector<EpisodeRecord>& episodes) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write CSV file '" + path + "'");
  out << "index,task_json,outcome,actions,objects,efficiency,clipped_actions,total_reward,"
         "target_dropped,objects_off_edge,objects_tipped\n";
  out << std::setprecision(17);
  for (const EpisodeRecord& e : episodes) {
    out << e.task.index << "," << csv_quote(sim::task_to_json_text(e.task)) << ","
        << sim::to_string(e.outcome) << "," << e.actions << "," << e.objects << "," << e.efficiency
        << "," << e.clipped_actions << "," << e.total_reward << "," << (e.target_dropped ? 1 : 0)
        << "," << e.objects_off_edge << "," << e.objects_tipped << "\n";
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
