#include "rhp/app/session_replay.h"

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include "rhp/app/agents.h"
#include "rhp/app/daemon_config.h"
#include "rhp/app/daemon_recording.h"
#include "rhp/app/planner_decision_source.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/canopen/codec.h"
#include "rhp/hal/perception/calibration.h"
#include "rhp/heuristic/default_models.h"
#include "rhp/sim/scene_json.h"
#include "rhp/sim/world.h"

namespace rhp::app {
namespace {

using recording::SessionError;
using recording::Stream;

[[noreturn]] void refuse_record(const std::string& file, std::uint64_t offset,
                                const std::string& what) {
  throw SessionError(file + ": offset " + std::to_string(offset) + ": decision record: " + what);
}

const nlohmann::json& field(const nlohmann::json& j, const char* name, const std::string& file,
                            std::uint64_t offset) {
  const auto it = j.find(name);
  if (it == j.end()) refuse_record(file, offset, std::string("no '") + name + "' field");
  return *it;
}

sim::JawCommand parse_jaw(const std::string& text, const std::string& file, std::uint64_t offset) {
  for (const sim::JawCommand jaw :
       {sim::JawCommand::kKeep, sim::JawCommand::kOpen, sim::JawCommand::kClose})
    if (text == sim::to_string(jaw)) return jaw;
  refuse_record(file, offset, "jaw '" + text + "' is not keep, open or close");
}

sim::Action parse_tool_action(const nlohmann::json& j, const char* name, const std::string& file,
                              std::uint64_t offset) {
  const nlohmann::json& a = field(j, name, file, offset);
  try {
    sim::Action action;
    action.dx = a.at("dx").get<double>();
    action.dy = a.at("dy").get<double>();
    action.dyaw = a.at("dyaw").get<double>();
    action.jaw = parse_jaw(a.at("jaw").get<std::string>(), file, offset);
    return action;
  } catch (const nlohmann::json::exception& e) {
    refuse_record(file, offset, std::string("'") + name + "': " + e.what());
  }
}

sim::SceneState parse_scene(const nlohmann::json& j, const char* name, const std::string& file,
                            std::uint64_t offset) {
  try {
    return field(j, name, file, offset).get<sim::SceneState>();
  } catch (const SessionError&) {
    throw;
  } catch (const std::exception& e) {
    refuse_record(file, offset, std::string("'") + name + "': " + e.what());
  }
}

/// A scratch directory removed with this object (the cell file's text is read from a file).
class ScratchDirectory {
 public:
  ScratchDirectory() {
    std::string pattern = (std::filesystem::temp_directory_path() / "rhp-replay-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error("cannot create a scratch directory in " +
                               std::filesystem::temp_directory_path().string());
    path_ = pattern;
  }
  ~ScratchDirectory() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDirectory(const ScratchDirectory&) = delete;
  ScratchDirectory& operator=(const ScratchDirectory&) = delete;
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace

RecordedDecision parse_decision_record(const std::string& payload, const std::string& file,
                                       std::uint64_t offset, std::int64_t stamp_ns) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(payload);
  } catch (const nlohmann::json::parse_error& e) {
    refuse_record(file, offset, std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) refuse_record(file, offset, "not a JSON object");
  RecordedDecision d;
  d.file = file;
  d.offset = offset;
  d.stamp_ns = stamp_ns;
  try {
    d.request_id = field(j, "request_id", file, offset).get<std::uint64_t>();
    d.seed = field(j, "seed", file, offset).get<std::uint64_t>();
    d.actions_taken = field(j, "actions_taken", file, offset).get<int>();
    d.rerooted = field(j, "rerooted", file, offset).get<bool>();
    for (const nlohmann::json& p : field(j, "priors", file, offset))
      d.priors.push_back({p.at("mass_kg").get<double>(), p.at("friction").get<double>()});
    d.value = field(j, "value", file, offset).get<double>();
    d.fallback = field(j, "fallback", file, offset).get<bool>();
    d.rollouts = field(j, "rollouts", file, offset).get<int>();
    d.rollouts_truncated = j.value("rollouts_truncated", 0);
    d.waves = j.value("waves", 0);
    d.stop = j.value("stop", std::string());
    if (j.contains("full_waves")) {
      d.full_waves = j.at("full_waves").get<int>();
      if (j.contains("last_wave")) {
        d.last_wave_cut = true;
        const nlohmann::json& last = j.at("last_wave");
        d.last_wave_known = !last.is_null();
        if (d.last_wave_known)
          for (const nlohmann::json& k : last)
            d.last_wave.push_back({k.at("index").get<int>(), k.at("actions").get<int>(),
                                   k.at("truncated").get<bool>()});
      }
    }
  } catch (const nlohmann::json::exception& e) {
    refuse_record(file, offset, e.what());
  }
  if (d.actions_taken < 0) refuse_record(file, offset, "'actions_taken' is negative");
  if (d.rollouts < 0) refuse_record(file, offset, "'rollouts' is negative");
  if (d.full_waves && *d.full_waves < 0) refuse_record(file, offset, "'full_waves' is negative");
  d.root = parse_scene(j, "root", file, offset);
  d.action = parse_tool_action(j, "action", file, offset);
  if (d.rerooted) {
    d.observed_start = parse_scene(j, "observed_start", file, offset);
    d.executing = parse_tool_action(j, "executing", file, offset);
  }
  const sim::SceneState& planned_from = d.rerooted ? d.observed_start : d.root;
  if (d.priors.size() != planned_from.objects.size())
    refuse_record(file, offset,
                  std::to_string(d.priors.size()) + " priors for " +
                      std::to_string(planned_from.objects.size()) + " objects");
  return d;
}

ActionDifference action_difference(const sim::Action& recorded, const sim::Action& replayed) {
  ActionDifference d;
  d.translation_m = std::hypot(replayed.dx - recorded.dx, replayed.dy - recorded.dy);
  d.yaw_rad = std::remainder(replayed.dyaw - recorded.dyaw, 2.0 * M_PI);
  d.jaw = replayed.jaw != recorded.jaw;
  return d;
}

// ---------------------------------------------------------------------------------------------

struct DecisionReplayer::State {
  sim::SimConfig sim;
  std::unique_ptr<sim::ActionSpace> space;
  std::unique_ptr<sim::Planner> planner;
  /// Values of truncated roll-outs' last states (a clone of the planner's heuristic).
  std::unique_ptr<sim::Heuristic> value_heuristic;
  ReplaySearchChange change;
  // Re-rooting, as PlannerDecisionSource does it: one World kept while the model is unchanged.
  std::unique_ptr<sim::World> reroot_world;
  sim::Task reroot_model;
};

DecisionReplayer::DecisionReplayer(const std::string& session_dir,
                                   const recording::Manifest& manifest,
                                   const ReplaySearchChange& change)
    : state_(std::make_unique<State>()) {
  if (change.rollouts && *change.rollouts < 0)
    throw ReplayOptionError("--rollouts " + std::to_string(*change.rollouts) + ": must be >= 0");
  if (change.budget_ms && !(*change.budget_ms > 0.0 && *change.budget_ms <= 600000.0))
    throw ReplayOptionError("--budget-ms " + std::to_string(*change.budget_ms) +
                            ": must be in (0, 600000]");
  if (change.rollouts && change.budget_ms)
    throw ReplayOptionError("--rollouts and --budget-ms: choose one (a count or a time budget)");
  if (!change.heuristic.empty() && !change.model.empty())
    throw ReplayOptionError("--heuristic and --model: choose one");
  state_->change = change;

  // The cell file as recorded, read through the daemon's own loaders.
  const std::string manifest_path = session_dir + "/manifest.json";
  const ScratchDirectory scratch;
  const std::string cell_path = scratch.path() + "/cell.yaml";
  {
    std::ofstream out(cell_path, std::ios::binary);
    out << manifest.config_text;
    if (!out) throw std::runtime_error("cannot write " + cell_path);
  }
  DaemonSettings settings;
  PlannerServiceOptions service;
  try {
    settings = load_daemon_settings(cell_path);
    service = cell_planner_options(settings, cell_path);
  } catch (const std::exception& e) {
    throw SessionError(manifest_path +
                       ": the recorded configuration (\"config\") cannot be used: " + e.what());
  }
  state_->sim = service.sim;
  state_->space = sim::make_action_space(service.space, state_->sim.actions);
  // The command-line overrides the session ran with (manifest "overrides") of the executive's
  // timing, by their cell-file key.
  rt::ExecutiveConfig& recorded = settings.executive.executive;
  const std::map<std::string, std::int64_t*> timing_overrides = {
      {"executive.lead_ms", &recorded.lead_ns},
      {"executive.replan_budget_ms", &recorded.replan_budget_ns},
      {"executive.ask_ahead_budget_ms", &recorded.ask_ahead_budget_ns}};
  for (const auto& [key, value] : manifest.overrides) {
    const auto target = timing_overrides.find(key);
    if (target == timing_overrides.end()) continue;
    char* end = nullptr;
    const double ms = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size() || !(ms >= 0.0))
      throw SessionError(manifest_path + ": overrides." + key + " is '" + value +
                         "', not a duration in ms");
    *target->second = static_cast<std::int64_t>(ms * 1e6);
  }
  timing_.lead_ns = recorded.lead_ns;
  timing_.replan_budget_ns = recorded.replan_budget_ns;
  timing_.min_budget_ns = recorded.min_budget_ns;
  timing_.ask_ahead_budget_ns = recorded.ask_ahead_budget_ns;
  timing_.lanes = service.planner.rollouts;
  timing_.max_rollouts = service.planner.max_rollouts;

  // What decides: the recorded cell's heuristic, checked against the recorded model hash.
  std::string heuristic = settings.planner.heuristic;
  if (!change.model.empty()) {
    if (!std::filesystem::is_regular_file(change.model))
      throw ReplayOptionError("--model " + change.model + ": no such file");
    heuristic = change.model;
    const std::string hash = hash_file(heuristic);
    search_changed_ = hash != manifest.model_hash;
    heuristic_description_ = heuristic + " (" + hash + ", recorded " + manifest.model_hash + ")";
  } else if (change.heuristic == "scripted" ||
             (change.heuristic.empty() && heuristic == "scripted")) {
    search_changed_ = manifest.model_hash != "scripted";
    heuristic = "scripted";
    heuristic_description_ = "scripted";
  } else {
    const bool from_option = !change.heuristic.empty();
    if (from_option) heuristic = heuristic::resolve_model_choice(change.heuristic, service.space);
    const std::string source = from_option ? "--heuristic " + heuristic
                                           : "the recorded cell's planner.heuristic " + heuristic;
    if (!std::filesystem::is_regular_file(heuristic))
      throw ReplayOptionError(source + ": no such file (--model FILE replays with another model)");
    const std::string hash = hash_file(heuristic);
    if (hash != manifest.model_hash)
      throw ReplayOptionError(source + " has hash " + hash + ", the session (" + manifest_path +
                              ") recorded model_hash " + manifest.model_hash + "; --model " +
                              heuristic + " replays with it anyway");
    heuristic_description_ = heuristic + " (" + hash + ")";
  }
  if (change.rollouts || change.budget_ms) search_changed_ = true;

  try {
    std::unique_ptr<sim::Heuristic> h = make_heuristic(heuristic, state_->sim, service.space);
    state_->value_heuristic = h->clone();
    state_->planner = std::make_unique<sim::Planner>(std::move(h), state_->sim, service.planner);
  } catch (const std::invalid_argument& e) {
    throw ReplayOptionError(std::string("heuristic ") + heuristic + ": " + e.what());
  }
}

DecisionReplayer::~DecisionReplayer() = default;

sim::SearchRoot DecisionReplayer::model_root(const RecordedDecision& d, std::uint64_t seed,
                                             sim::Task& task, sim::WorldSnapshot& snapshot) {
  State& s = *state_;
  const sim::SceneState& planned_from = d.rerooted ? d.observed_start : d.root;
  try {
    task = planner_model_task(planned_from, d.priors);
    snapshot = sim::World::snapshot_of_scene(task, s.sim.world, planned_from);
  } catch (const std::invalid_argument& e) {
    refuse_record(d.file, d.offset, std::string("the planner cannot model its root: ") + e.what());
  }
  if (d.rerooted) {
    if (!s.reroot_world || !sim::same_model(s.reroot_model, task)) {
      s.reroot_model = task;
      s.reroot_world = std::make_unique<sim::World>(s.reroot_model, s.sim.world);
    }
    s.reroot_world->restore(snapshot);
    (void)s.reroot_world->execute(d.executing);
    snapshot = s.reroot_world->snapshot();
  }
  sim::SearchRoot root;
  root.task = &task;
  root.snapshot = &snapshot;
  root.actions_taken = d.actions_taken;
  root.seed = seed;
  return root;
}

ActionValue DecisionReplayer::evaluate_action(const RecordedDecision& d, const sim::Action& action,
                                              int rollouts, std::uint64_t seed) {
  State& s = *state_;
  if (rollouts < 1 || rollouts > s.planner->options().max_rollouts)
    throw ReplayOptionError("evaluation roll-outs " + std::to_string(rollouts) +
                            ": must be in [1, " +
                            std::to_string(s.planner->options().max_rollouts) + "]");
  sim::Task task;
  sim::WorldSnapshot snapshot;
  sim::SearchRoot root = model_root(d, seed, task, snapshot);
  root.first_action = &action;
  const sim::SearchResult& result =
      s.planner->search(root, *s.space, sim::TerminationCondition::rollout_limit(rollouts));
  ActionValue v;
  double sum = 0.0;
  double sum_sq = 0.0;
  for (const sim::RolloutRecord& r : result.rollouts) {
    if (r.truncated || std::isnan(r.score)) continue;
    sum += r.score;
    sum_sq += r.score * r.score;
    ++v.rollouts;
  }
  if (v.rollouts == 0) return v;
  const double n = v.rollouts;
  v.mean = sum / n;
  const double variance =
      v.rollouts > 1 ? std::max(0.0, (sum_sq - n * v.mean * v.mean) / (n - 1)) : 0.0;
  v.standard_error = std::sqrt(variance / n);
  return v;
}

DecisionVerdict DecisionReplayer::replay_count(const RecordedDecision& d, int rollouts) {
  ReplaySearchChange change = state_->change;
  change.budget_ms.reset();
  change.rollouts = rollouts;
  return replay_with(d, change);
}

struct DecisionReplayPool::Shared {
  std::mutex mutex;
  std::condition_variable work_ready;                            ///< a queued decision, or stopping
  std::condition_variable work_done;                             ///< a verdict, or an error
  std::deque<std::pair<std::uint64_t, RecordedDecision>> queue;  ///< by submission number
  std::map<std::uint64_t, DecisionVerdict> finished;             ///< by submission number
  std::uint64_t submitted = 0;
  std::uint64_t taken = 0;  ///< submission numbers below this are handed out
  std::exception_ptr error;
  bool stopping = false;
};

DecisionReplayPool::DecisionReplayPool(const std::string& session_dir,
                                       const recording::Manifest& manifest,
                                       const ReplaySearchChange& change, int workers)
    : shared_(std::make_unique<Shared>()) {
  if (workers < 1)
    throw ReplayOptionError("decision workers " + std::to_string(workers) + ": must be >= 1");
  for (int k = 0; k < workers; ++k)
    replayers_.push_back(std::make_unique<DecisionReplayer>(session_dir, manifest, change));
  for (auto& r : replayers_) threads_.emplace_back([this, p = r.get()] { work(*p); });
}

DecisionReplayPool::~DecisionReplayPool() {
  {
    const std::lock_guard<std::mutex> lock(shared_->mutex);
    shared_->stopping = true;
    shared_->queue.clear();
  }
  shared_->work_ready.notify_all();
  for (std::thread& t : threads_) t.join();
}

void DecisionReplayPool::work(DecisionReplayer& replayer) {
  Shared& s = *shared_;
  for (;;) {
    std::pair<std::uint64_t, RecordedDecision> item;
    {
      std::unique_lock<std::mutex> lock(s.mutex);
      s.work_ready.wait(lock, [&] { return s.stopping || !s.queue.empty(); });
      if (s.stopping) return;
      item = std::move(s.queue.front());
      s.queue.pop_front();
    }
    DecisionVerdict verdict;
    std::exception_ptr error;
    try {
      verdict = replayer.replay(item.second);
    } catch (...) {
      error = std::current_exception();
    }
    {
      const std::lock_guard<std::mutex> lock(s.mutex);
      if (error && !s.error) s.error = error;
      if (!error) s.finished.emplace(item.first, std::move(verdict));
    }
    s.work_done.notify_all();
  }
}

void DecisionReplayPool::submit(RecordedDecision decision) {
  Shared& s = *shared_;
  std::unique_lock<std::mutex> lock(s.mutex);
  const auto limit = static_cast<std::uint64_t>(2 * replayers_.size());
  // Queued or running: submitted, neither taken by take() nor finished.
  s.work_done.wait(lock,
                   [&] { return s.error || s.submitted - s.taken - s.finished.size() < limit; });
  if (s.error) std::rethrow_exception(s.error);
  s.queue.emplace_back(s.submitted++, std::move(decision));
  lock.unlock();
  s.work_ready.notify_one();
}

std::vector<DecisionVerdict> DecisionReplayPool::take(bool all) {
  Shared& s = *shared_;
  std::vector<DecisionVerdict> out;
  std::unique_lock<std::mutex> lock(s.mutex);
  for (;;) {
    if (s.error) std::rethrow_exception(s.error);
    const auto it = s.finished.find(s.taken);
    if (it != s.finished.end()) {
      out.push_back(std::move(it->second));
      s.finished.erase(it);
      ++s.taken;
      continue;
    }
    if (!all || s.taken == s.submitted) break;
    s.work_done.wait(lock);
  }
  lock.unlock();
  s.work_done.notify_all();  // room for submit()
  return out;
}

DecisionVerdict DecisionReplayer::replay(const RecordedDecision& d) {
  return replay_with(d, state_->change);
}

DecisionVerdict DecisionReplayer::replay_with(const RecordedDecision& d,
                                              const ReplaySearchChange& change) {
  State& s = *state_;
  sim::Task task;
  sim::WorldSnapshot snapshot;
  const sim::SearchRoot root = model_root(d, d.seed, task, snapshot);

  DecisionVerdict v;
  v.request_id = d.request_id;
  v.stamp_ns = d.stamp_ns;
  v.recorded_action = d.action;
  v.recorded_value = d.value;
  v.recorded_rollouts = d.rollouts;

  const int lanes = s.planner->options().rollouts;
  const int cap = s.planner->options().max_rollouts;
  const bool changed = change.budget_ms || change.rollouts;
  const bool cut_set = !changed && d.full_waves && d.last_wave_cut && d.last_wave_known;
  // The recorded work as a count-limited search: every roll-out it ran to its end (a cut-short
  // last wave: all of that wave, of which only the kept ones count, below).
  int count = d.rollouts;
  if (change.rollouts) count = *change.rollouts;
  if (!changed && d.full_waves) count = std::min(cap, (*d.full_waves + (cut_set ? 1 : 0)) * lanes);
  const sim::TerminationCondition stop =
      change.budget_ms ? sim::TerminationCondition::budget_ms(*change.budget_ms)
                       : sim::TerminationCondition::rollout_limit(count);
  const sim::SearchResult& result = s.planner->search(root, *s.space, stop);
  v.search_ms = result.elapsed_ms;
  v.exact_work = !changed && (!d.last_wave_cut || d.last_wave_known);

  sim::Action action = result.action;
  double score = result.score;
  bool fallback = result.fallback;
  int completed = result.rollouts_completed;
  if (cut_set) {
    // The planner's choice (update_best) over the recorded set only: the full waves, then the
    // last wave's kept roll-outs, a truncated one scored as the planner scored it
    // (collect_wave): its first d rewards, bootstrapped with the value of s_d.
    const int earlier = *d.full_waves * lanes;
    const double gamma = s.sim.reward.discount;
    const sim::RolloutRecord* best = nullptr;
    double best_score = 0.0;
    completed = 0;
    for (const sim::RolloutRecord& r : result.rollouts) {
      double r_score = r.score;
      if (r.index >= earlier) {
        const auto kept = std::find_if(d.last_wave.begin(), d.last_wave.end(),
                                       [&](const KeptRollout& k) { return k.index == r.index; });
        if (kept == d.last_wave.end()) continue;
        if (kept->truncated) {
          const auto depth = static_cast<std::size_t>(kept->actions);
          if (depth < 1 || depth > r.rewards.size() || depth > r.predicted.size())
            refuse_record(d.file, d.offset,
                          "last_wave: roll-out " + std::to_string(r.index) + " truncated after " +
                              std::to_string(kept->actions) + " actions, but it ran " +
                              std::to_string(r.rewards.size()));
          r_score = 0.0;
          double discount = 1.0;
          for (std::size_t t = 0; t < depth; ++t) {
            r_score += discount * r.rewards[t];
            discount *= gamma;
          }
          const std::vector<const sim::SceneState*> states{&r.predicted[depth - 1]};
          sim::Rng rng = sim::Rng::derive(d.seed, static_cast<std::uint64_t>(r.index));
          const std::vector<sim::Rng*> rngs{&rng};
          std::vector<sim::HeuristicOutput> outs;
          s.value_heuristic->evaluate(states, *s.space, rngs, outs);
          r_score += discount * outs.at(0).value;
        } else {
          ++completed;
        }
      } else {
        ++completed;
      }
      if (std::isnan(r_score)) continue;
      if (best == nullptr || r_score > best_score) {
        best = &r;
        best_score = r_score;
      }
    }
    if (best != nullptr) {
      action = best->actions.front();
      score = best_score;
      fallback = false;
    } else {
      // Nothing kept: the planner's fallback, the policy's sample at the root.
      const sim::SearchResult& none =
          s.planner->search(root, *s.space, sim::TerminationCondition::rollout_limit(0));
      action = none.action;
      score = none.score;
      fallback = true;
    }
  }

  v.replayed_action = action;
  v.replayed_value = score;
  v.replayed_rollouts = completed;
  v.replayed_fallback = fallback;
  // Bit for bit: the same action and the same value (NaN only equals NaN here).
  const bool same_value = score == d.value || (std::isnan(score) && std::isnan(d.value));
  v.identical = action == d.action && same_value && fallback == d.fallback;
  return v;
}

// ---------------------------------------------------------------------------------------------

namespace {

[[noreturn]] void refuse_at(const PlaybackRecord& r, const std::string& what) {
  throw SessionError(r.file + ": offset " + std::to_string(r.record.offset) + ": " + what);
}

/// The JPEG or PNG frame of a camera record, decoded as perception would see it.
bool decode_frame(const recording::Record& record, hal::camera::Frame& out) {
  recording::CameraFrameHeader header;
  if (!recording::decode_camera_header(record.payload, header)) return false;
  const std::vector<unsigned char> encoded(record.payload.begin() + recording::kCameraHeaderBytes,
                                           record.payload.end());
  out.image = cv::imdecode(encoded, cv::IMREAD_COLOR);
  out.capture_ns = header.capture_ns;
  out.sequence = header.sequence;
  return !out.image.empty();
}

hal::perception::ObjectRegistry registry_from_catalogue(const nlohmann::json& catalogue) {
  hal::perception::ObjectRegistry registry;
  for (const nlohmann::json& o : catalogue) {
    hal::perception::ObjectSpec spec;
    const std::string shape = o.at("shape").get<std::string>();
    spec.shape = shape == scene::to_string(scene::ShapeKind::kCylinder)
                     ? scene::ShapeKind::kCylinder
                     : scene::ShapeKind::kBox;
    spec.size_x = o.at("size_x").get<double>();
    spec.size_y = o.at("size_y").get<double>();
    spec.height = o.at("height").get<double>();
    spec.is_target = o.at("target").get<bool>();
    registry[o.at("id").get<int>()] = spec;
  }
  return registry;
}

}  // namespace

struct PendingPerception {
  nlohmann::json json;
  std::string where;  ///< "<file>: offset N", for errors
};

struct PerceptionReplayer::State {
  std::unique_ptr<hal::perception::MarkerPerception> perception;
  /// Frames waiting for their perception record, and records waiting for their frame, by
  /// sequence (at most 64 of each: an unpaired one is outside the played window).
  std::map<std::uint64_t, hal::camera::Frame> waiting_frames;
  std::map<std::uint64_t, PendingPerception> waiting_records;
  bool have_registry = false;
  std::optional<std::set<std::uint64_t>> only_frames;  ///< set_only_frames
};

PerceptionReplayer::PerceptionReplayer(const std::string& session_dir,
                                       const recording::Manifest& manifest)
    : state_(std::make_unique<State>()) {
  // How rhpd perceived: its perception_start event.
  const auto events_file = manifest.stream_files.find(Stream::kEvents);
  const auto camera_file = manifest.stream_files.find(Stream::kCamera);
  if (events_file == manifest.stream_files.end() || camera_file == manifest.stream_files.end()) {
    totals_.disabled_reason = "the session has no events or camera stream";
    return;
  }
  nlohmann::json start;
  {
    recording::StreamReader events(session_dir + "/" + events_file->second);
    recording::Record record;
    recording::ReadResult result;
    while ((result = events.next(record)) == recording::ReadResult::kRecord) {
      if (record.type != recording::kEventType) continue;
      const nlohmann::json j = nlohmann::json::parse(record.payload, nullptr, false);
      if (j.is_object() && j.value("kind", std::string()) == "perception_start") {
        start = j;
        break;
      }
    }
    if (result == recording::ReadResult::kCorrupt) throw SessionError(events.problem());
  }
  if (start.is_null()) {
    totals_.disabled_reason =
        "the session has no perception_start event (rhpd observed without the camera, or "
        "recorded before the event existed)";
    return;
  }
  const std::string source = session_dir + "/" + events_file->second + ": perception_start";
  hal::camera::CameraConfig camera;
  hal::perception::PerceptionConfig perception_config;
  int calibration_frames = 10;
  std::string calibration_file;
  try {
    const ScratchDirectory scratch;
    const std::string camera_path = scratch.path() + "/camera.yaml";
    std::ofstream(camera_path, std::ios::binary) << start.at("camera_config").get<std::string>();
    camera = hal::camera::load_camera_config(camera_path);
    perception_config = hal::perception::load_perception_config(camera_path);
    calibration_frames = start.at("calibration_frames").get<int>();
    calibration_file = start.at("calibration_file").get<std::string>();
    totals_.recorded_calibration_rms_px = start.at("calibration_rms_px").get<double>();
  } catch (const std::exception& e) {
    throw SessionError(source + ": " + e.what());
  }
  hal::perception::CameraCalibration calibration;
  if (!calibration_file.empty()) {
    if (!std::filesystem::is_regular_file(calibration_file)) {
      totals_.disabled_reason = "rhpd's calibration file " + calibration_file + " is not here";
      return;
    }
    calibration = hal::perception::load_calibration(calibration_file);
  } else {
    // rhpd calibrated from the camera's first frames of the empty table; they are recorded.
    recording::StreamReader frames(session_dir + "/" + camera_file->second);
    std::vector<cv::Mat> images;
    recording::Record record;
    recording::ReadResult result = recording::ReadResult::kEnd;
    while (static_cast<int>(images.size()) < calibration_frames &&
           (result = frames.next(record)) == recording::ReadResult::kRecord) {
      hal::camera::Frame frame;
      if (decode_frame(record, frame)) images.push_back(frame.image);
    }
    if (static_cast<int>(images.size()) < calibration_frames) {
      if (result == recording::ReadResult::kCorrupt) throw SessionError(frames.problem());
      totals_.disabled_reason = "fewer than " + std::to_string(calibration_frames) +
                                " decodable camera frames to calibrate from";
      return;
    }
    try {
      calibration =
          hal::perception::calibrate_from_frames(images, camera.intrinsics, camera.table_markers);
    } catch (const std::exception& e) {
      totals_.disabled_reason = std::string("calibration from the recorded frames: ") + e.what();
      return;
    }
  }
  totals_.calibration_rms_px = calibration.rms_reprojection_px;
  state_->perception = std::make_unique<hal::perception::MarkerPerception>(
      perception_config, camera.table_markers, calibration, hal::perception::ObjectRegistry{});
  totals_.enabled = true;
}

PerceptionReplayer::~PerceptionReplayer() = default;

void PerceptionReplayer::play(const PlaybackRecord& r) {
  if (!totals_.enabled) return;
  State& s = *state_;
  if (r.stream == Stream::kEvents && r.record.type == recording::kEventType) {
    const nlohmann::json j = nlohmann::json::parse(r.record.payload, nullptr, false);
    if (!j.is_object() || j.value("kind", std::string()) != "task_start") return;
    if (!j.contains("catalogue")) {
      totals_.enabled = false;
      totals_.disabled_reason = "the task_start event has no catalogue (recorded before it did)";
      return;
    }
    try {
      s.perception->set_registry(registry_from_catalogue(j.at("catalogue")));
    } catch (const std::exception& e) {
      refuse_at(r, std::string("task_start: catalogue: ") + e.what());
    }
    s.have_registry = true;
    s.waiting_frames.clear();
    s.waiting_records.clear();
    return;
  }
  // A frame and its perception record pair up by sequence in whichever order they were recorded.
  if (r.stream == Stream::kCamera) {
    if (s.only_frames) {
      recording::CameraFrameHeader header;
      if (!recording::decode_camera_header(r.record.payload, header) ||
          s.only_frames->count(header.sequence) == 0)
        return;  // not one the daemon acted on: not decoded at all
    }
    hal::camera::Frame frame;
    if (!decode_frame(r.record, frame)) return;  // perception never saw it either
    const auto waiting = s.waiting_records.find(frame.sequence);
    if (waiting != s.waiting_records.end()) {
      const PendingPerception recorded = std::move(waiting->second);
      s.waiting_records.erase(s.waiting_records.begin(), std::next(waiting));
      compare(frame, recorded.json, recorded.where);
      return;
    }
    s.waiting_frames[frame.sequence] = std::move(frame);
    while (s.waiting_frames.size() > 64) s.waiting_frames.erase(s.waiting_frames.begin());
    return;
  }
  if (r.stream != Stream::kScene || r.record.type != recording::kPerceptionType || !s.have_registry)
    return;
  nlohmann::json recorded = nlohmann::json::parse(r.record.payload, nullptr, false);
  if (!recorded.is_object() || !recorded.contains("frame") ||
      !recorded.at("frame").is_number_unsigned())
    refuse_at(r, "perception record: not a JSON object with a 'frame' sequence");
  const auto sequence = recorded.at("frame").get<std::uint64_t>();
  if (s.only_frames && s.only_frames->count(sequence) == 0) return;
  const std::string where = r.file + ": offset " + std::to_string(r.record.offset);
  const auto frame = s.waiting_frames.find(sequence);
  if (frame == s.waiting_frames.end()) {
    s.waiting_records[sequence] = {std::move(recorded), where};
    while (s.waiting_records.size() > 64) s.waiting_records.erase(s.waiting_records.begin());
    return;
  }
  const hal::camera::Frame image = std::move(frame->second);
  s.waiting_frames.erase(s.waiting_frames.begin(), std::next(frame));
  compare(image, recorded, where);
}

void PerceptionReplayer::set_only_frames(std::set<std::uint64_t> sequences) {
  state_->only_frames = std::move(sequences);
}

std::set<std::uint64_t> acted_frames(const std::string& session_dir,
                                     const recording::Manifest& manifest) {
  std::set<std::uint64_t> frames;
  const auto file = manifest.stream_files.find(Stream::kDecision);
  if (file == manifest.stream_files.end()) return frames;
  (void)recording::for_each_record(
      session_dir + "/" + file->second, [&](const recording::Record& r) {
        if (r.type != recording::kStageTimingType) return;
        const nlohmann::json j = nlohmann::json::parse(r.payload, nullptr, false);
        if (!j.is_object() || !j.contains("stamps")) return;
        const nlohmann::json& stamps = j["stamps"];
        if (stamps.contains("frame") && stamps["frame"].is_number_unsigned())
          frames.insert(stamps["frame"].get<std::uint64_t>());
      });
  return frames;
}

void PerceptionReplayer::compare(const hal::camera::Frame& frame, const nlohmann::json& recorded,
                                 const std::string& where) {
  const hal::perception::ObservedScene seen = state_->perception->observe(frame);
  ++totals_.frames;
  if (seen.trustworthy() != recorded.value("trustworthy", false)) ++totals_.trust_mismatches;
  std::map<int, const scene::SceneObject*> replayed;
  for (const scene::SceneObject& o : seen.scene.objects) replayed[o.id] = &o;
  std::size_t matched = 0;
  try {
    for (const nlohmann::json& o : recorded.at("objects")) {
      const auto found = replayed.find(o.at("id").get<int>());
      if (found == replayed.end()) {
        ++totals_.object_mismatches;
        continue;
      }
      ++matched;
      const scene::SceneObject& p = *found->second;
      totals_.position_diff_mm.push_back(
          1000.0 * std::hypot(p.x - o.at("x").get<double>(), p.y - o.at("y").get<double>()));
      totals_.yaw_diff_rad.push_back(
          std::abs(std::remainder(p.yaw - o.at("yaw").get<double>(), 2.0 * M_PI)));
    }
  } catch (const nlohmann::json::exception& e) {
    throw SessionError(where + ": perception record: " + e.what());
  }
  totals_.object_mismatches += replayed.size() - matched;
}

// ---------------------------------------------------------------------------------------------

void parse_stream_list(const std::string& text, PlaybackOptions& options) {
  std::set<Stream> streams;
  bool can = false;
  std::stringstream in(text);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    if (name == "can") {
      can = true;
      continue;
    }
    const std::optional<Stream> stream = recording::parse_stream(name);
    if (!stream)
      throw ReplayOptionError("--streams " + text + ": unknown stream '" + name +
                              "' (scene, decision, telemetry, command, events, camera, can)");
    streams.insert(*stream);
  }
  if (streams.empty() && !can) throw ReplayOptionError("--streams '" + text + "': names no stream");
  options.streams = streams;
  options.can = can;
  options.can_only = streams.empty();
}

namespace {

std::uint32_t parse_can_id(const std::string& item, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const unsigned long value = std::strtoul(item.c_str(), &end, 0);
  if (item.empty() || end != item.c_str() + item.size() || errno != 0 || value > 0x1FFFFFFFUL)
    throw ReplayOptionError("--can-ids " + text + ": '" + item +
                            "' is not a CAN identifier (0x0 .. 0x1FFFFFFF)");
  return static_cast<std::uint32_t>(value);
}

}  // namespace

bool CanIdFilter::accepts(std::uint32_t id) const noexcept {
  if (ranges.empty()) return true;
  for (const auto& [low, high] : ranges)
    if (id >= low && id <= high) return true;
  return false;
}

CanIdFilter parse_can_ids(const std::string& text) {
  CanIdFilter filter;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    const std::size_t dash = item.find('-');
    const std::uint32_t low = parse_can_id(item.substr(0, dash), text);
    const std::uint32_t high =
        dash == std::string::npos ? low : parse_can_id(item.substr(dash + 1), text);
    if (high < low)
      throw ReplayOptionError("--can-ids " + text + ": range '" + item + "' ends before it starts");
    filter.ranges.emplace_back(low, high);
  }
  if (filter.ranges.empty())
    throw ReplayOptionError("--can-ids '" + text + "': names no identifier");
  return filter;
}

std::map<std::string, std::string> parse_interface_map(const std::string& text) {
  std::map<std::string, std::string> map;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw ReplayOptionError("--map " + text + ": '" + item +
                              "' is not RECORDED=OUTPUT (e.g. vcan0=can0)");
    map[item.substr(0, eq)] = item.substr(eq + 1);
  }
  return map;
}

struct SessionPlayback::Source {
  Stream stream;
  std::unique_ptr<recording::StreamReader> reader;
  recording::Record ahead;
  bool has_ahead = false;
};

SessionPlayback::SessionPlayback(const std::string& session_dir,
                                 const recording::Manifest& manifest,
                                 const PlaybackOptions& options, lockfree::ManualClock& clock)
    : options_(options), clock_(clock) {
  if (!(options.rate >= 0.0) || options.rate > 1000.0)
    throw ReplayOptionError("--rate " + std::to_string(options.rate) + ": must be in (0, 1000]");
  if (!(options.start_s >= 0.0))
    throw ReplayOptionError("--start " + std::to_string(options.start_s) + ": must be >= 0");
  if (!(options.end_s > options.start_s))
    throw ReplayOptionError("--end " + std::to_string(options.end_s) + ": must be after --start " +
                            std::to_string(options.start_s));
  window_start_ns_ =
      manifest.start_runtime_ns + static_cast<std::int64_t>(std::llround(options.start_s * 1e9));
  window_end_ns_ = std::isinf(options.end_s)
                       ? std::numeric_limits<std::int64_t>::max()
                       : manifest.start_runtime_ns +
                             static_cast<std::int64_t>(std::llround(options.end_s * 1e9));
  for (const Stream stream : recording::kAllStreams) {
    if (!options.plays(stream)) continue;
    const auto file = manifest.stream_files.find(stream);
    if (file == manifest.stream_files.end()) continue;
    auto source = std::make_unique<Source>();
    source->stream = stream;
    source->reader = std::make_unique<recording::StreamReader>(session_dir + "/" + file->second);
    sources_.push_back(std::move(source));
  }
  for (auto& source : sources_) (void)refill(*source);
  if (options.can && manifest.can_log) open_can_log(session_dir + "/" + *manifest.can_log);
}

void SessionPlayback::open_can_log(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec) || std::filesystem::file_size(path, ec) == 0)
    return;  // no frame was logged (no arm in this run)
  // The log's stamps are wall time: its own clock plus the offset in "<log>.time" (can_log.h).
  std::int64_t wall_minus_clock_ns = 0;
  {
    std::ifstream time_file(path + ".time");
    std::string line;
    bool found = false;
    while (std::getline(time_file, line)) {
      const std::string key = "wall_minus_monotonic_ns:";
      if (line.rfind(key, 0) != 0) continue;
      try {
        wall_minus_clock_ns = std::stoll(line.substr(key.size()));
        found = true;
      } catch (const std::exception&) {
        throw SessionError(path + ".time: '" + line + "' holds no offset in ns");
      }
    }
    if (!found) throw SessionError(path + ".time: no wall_minus_monotonic_ns line");
  }
  try {
    can_in_ = std::make_unique<hal::can::CanLogReader>(path);
  } catch (const std::exception& e) {
    throw SessionError(e.what());
  }
  can_file_ = path;
  can_wall_minus_clock_ns_ = wall_minus_clock_ns;
  (void)refill_can();
}

bool SessionPlayback::refill_can() {
  can_has_ahead_ = false;
  if (!can_in_) return false;
  hal::can::CanLogEntry e;
  try {
    while (can_in_->next(e)) {
      e.timestamp_ns -= can_wall_minus_clock_ns_;
      // The log is in stamp order (the recorder's stamps never go back, nor do candump's): the
      // first frame past the window ends it.
      if (e.timestamp_ns > window_end_ns_) break;
      if (e.timestamp_ns < window_start_ns_ || !options_.can_ids.accepts(e.frame.id)) continue;
      can_ahead_ = std::move(e);
      can_has_ahead_ = true;
      return true;
    }
  } catch (const std::exception& error) {
    throw SessionError(error.what());  // names the file and the line (hal::can::CanLogError)
  }
  can_in_.reset();
  return false;
}

SessionPlayback::~SessionPlayback() = default;

bool SessionPlayback::refill(Source& source) {
  source.has_ahead = false;
  while (source.reader) {
    const recording::ReadResult result = source.reader->next(source.ahead);
    if (result == recording::ReadResult::kCorrupt) throw SessionError(source.reader->problem());
    if (result != recording::ReadResult::kRecord) {
      if (result == recording::ReadResult::kTornTail) torn_.push_back(source.reader->problem());
      source.reader.reset();
      return false;
    }
    if (source.ahead.stamp_ns < window_start_ns_) continue;
    if (source.ahead.stamp_ns > window_end_ns_) {
      source.reader.reset();  // stamps never decrease: nothing later is in the window
      return false;
    }
    source.has_ahead = true;
    return true;
  }
  return false;
}

bool SessionPlayback::next(PlaybackRecord& out) {
  Source* earliest = nullptr;
  for (auto& source : sources_)
    if (source->has_ahead &&
        (earliest == nullptr || source->ahead.stamp_ns < earliest->ahead.stamp_ns))
      earliest = source.get();
  const bool can_first =
      can_has_ahead_ && (earliest == nullptr || can_ahead_.timestamp_ns < earliest->ahead.stamp_ns);
  if (earliest == nullptr && !can_first) return false;
  PlaybackControl::Turn turn;
  if (control_ != nullptr) {
    turn = control_->wait_turn();
    if (turn.quit) return false;
    wall_start_ns_ += turn.waited_ns;  // paused time is not playing time
  }
  last_was_step_ = turn.stepped;
  if (can_first) {
    out.is_can = true;
    out.can = std::move(can_ahead_);
    out.file = can_file_;
    (void)refill_can();
    out.record = recording::Record{};
    out.record.stamp_ns = out.can.timestamp_ns;
  } else {
    out.is_can = false;
    out.stream = earliest->stream;
    out.file = earliest->reader->path();
    out.record = std::move(earliest->ahead);
  }
  const std::int64_t stamp = out.record.stamp_ns;
  if (!started_) {
    started_ = true;
    first_stamp_ns_ = stamp;
    wall_start_ns_ = lockfree::monotonic_clock().now_ns();
  }
  last_stamp_ns_ = stamp;
  if (options_.rate > 0.0) {
    // Paced: the record is due (stamp - first) / rate after the first one, in real time.
    const auto offset_ns =
        static_cast<std::int64_t>(static_cast<double>(stamp - first_stamp_ns_) / options_.rate);
    if (turn.stepped) {
      // A step plays now; the pacing after it counts from here.
      wall_start_ns_ = lockfree::monotonic_clock().now_ns() - offset_ns;
    } else {
      lockfree::monotonic_clock().sleep_until_ns(wall_start_ns_ + offset_ns);
    }
  }
  clock_.set(stamp);
  if (!can_first) (void)refill(*earliest);
  return true;
}

CanOutput::CanOutput(std::string default_iface, std::map<std::string, std::string> map)
    : default_iface_(std::move(default_iface)), map_(std::move(map)) {}

CanOutput::~CanOutput() = default;

void CanOutput::send(const hal::can::CanLogEntry& entry) {
  auto bus = buses_.find(entry.iface);
  if (bus == buses_.end()) {
    const auto mapped = map_.find(entry.iface);
    const std::string& target = mapped != map_.end() ? mapped->second : default_iface_;
    bus = buses_.emplace(entry.iface, hal::can::open_bus(target)).first;
  }
  hal::can::CanFrame frame = entry.frame;
  frame.timestamp_ns = 0;  // a frame built for sending
  if (bus->second->send(frame) == hal::can::SendStatus::kOk)
    ++sent_;
  else
    ++failed_;
}

void CanopenReplay::frame(const hal::can::CanLogEntry& entry, std::int64_t runtime_ns) {
  ++frames_;
  const hal::can::CanFrame& f = entry.frame;
  if (f.extended || f.rtr || f.error) return;
  namespace co = hal::canopen;
  const std::uint32_t function = co::function_of(f.id);
  const int node = co::node_of(f.id);
  if (node == 0) return;  // NMT, SYNC: the master's own
  if (function == co::kCobTpdo1) {
    const std::optional<co::TpdoFeedback> fb = co::decode_tpdo1(f);
    if (!fb) return;
    DriveReplay& d = drives_[node];
    d.node = node;
    ++d.tpdos;
    const co::Cia402State state = co::decode_statusword(fb->statusword);
    if (d.transitions.empty() || state != d.state) d.transitions.emplace_back(runtime_ns, state);
    d.state = state;
  } else if (const std::optional<co::Heartbeat> hb = co::decode_heartbeat(f)) {
    DriveReplay& d = drives_[node];
    d.node = node;
    ++d.heartbeats;
    d.nmt = co::to_string(hb->state);
  } else if (function == co::kCobEmcy && co::decode_emcy(f)) {
    DriveReplay& d = drives_[node];
    d.node = node;
    ++d.emcys;
  }
}

void CanopenReplay::telemetry(const std::string& payload) {
  if (drives_.empty()) return;
  const nlohmann::json j = nlohmann::json::parse(payload, nullptr, false);
  if (!j.is_object() || !j.contains("all_enabled")) return;
  // The drives are the nodes that send TPDOs (the master heartbeats as a node too).
  bool decoded_all_enabled = true;
  bool any_drive = false;
  for (const auto& [node, d] : drives_) {
    if (d.tpdos == 0) continue;
    any_drive = true;
    decoded_all_enabled =
        decoded_all_enabled && d.state == hal::canopen::Cia402State::kOperationEnabled;
  }
  if (!any_drive) return;
  ++compared_;
  if (j.at("all_enabled").get<bool>() == decoded_all_enabled) ++agreed_;
}

}  // namespace rhp::app
