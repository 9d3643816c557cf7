#include "rhp/app/daemon_recording.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

#include "rhp/heuristic/learned/model_info.h"
#include "rhp/sim/scene_json.h"

namespace rhp::app {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// <UTC now as YYYYmmddTHHMMSSZ>-<pid>: sorts by start time, unique per process.
std::string session_name() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  return std::string(stamp) + "-" + std::to_string(static_cast<long>(getpid()));
}

nlohmann::json tool_action_json(const scene::ToolAction& a) {
  return {{"dx", a.dx}, {"dy", a.dy}, {"dyaw", a.dyaw}, {"jaw", scene::to_string(a.jaw)}};
}

/// The roll-outs behind a result. Every wave but the last one ran all of its roll-outs to
/// their ends (the planner stops only in its last wave), so they are `full_waves` * N roll-outs
/// 0 ..; a last wave the stop cut short kept only the roll-outs that had ended by then and the
/// ones it truncated, which no count says: `last_wave` lists them (index, actions simulated,
/// truncated; PlanResult::last_wave, kept whatever the summaries' cap). Absent when the last wave
/// ran to its end.
void add_rollout_set(nlohmann::json& j, const sim::PlanResult& r, int lanes, int max_rollouts) {
  if (r.waves < 1) {
    j["full_waves"] = 0;
    return;
  }
  const int earlier = (r.waves - 1) * lanes;  // roll-outs of the waves before the last one
  const int started_last = std::min(lanes, max_rollouts - earlier);
  const bool last_ran_out =
      r.rollouts_truncated == 0 && r.rollouts_completed == earlier + started_last;
  if (last_ran_out) {
    j["full_waves"] = r.waves;
    return;
  }
  j["full_waves"] = r.waves - 1;
  nlohmann::json last = nlohmann::json::array();
  for (const sim::PlanResult::LastWaveRollout& s : r.last_wave)
    if (s.index >= earlier)
      last.push_back({{"index", s.index}, {"actions", s.length}, {"truncated", s.truncated}});
  j["last_wave"] = std::move(last);
}

}  // namespace

nlohmann::json decision_record_json(const PlannerDecisionSource& planner) {
  const rt::DecisionRequest& q = planner.last_delivered_request();
  const sim::PlanResult& r = planner.last_delivered();
  nlohmann::json priors = nlohmann::json::array();
  for (const sim::ObjectPrior& p : planner.last_delivered_priors())
    priors.push_back({{"mass_kg", p.mass_kg}, {"friction", p.friction}});
  nlohmann::json j = {{"request_id", q.id},
                      {"seed", planner.last_delivered_seed()},
                      {"actions_taken", q.actions_taken},
                      {"deadline_ns", q.deadline_ns},
                      {"root", q.root},
                      {"rerooted", q.has_observed_start},
                      {"priors", priors},
                      {"action", tool_action_json(r.action)},
                      {"value", r.score},
                      {"fallback", r.fallback},
                      {"rollouts", r.rollouts_completed},
                      {"rollouts_truncated", r.rollouts_truncated},
                      {"waves", r.waves},
                      {"stop", sim::to_string(r.stop)},
                      {"queue_ns", static_cast<std::int64_t>(r.queue_ms * 1e6)},
                      {"search_ns", static_cast<std::int64_t>(r.search_ms * 1e6)},
                      {"published_ns", r.published_ns},
                      {"late", r.deadline_missed}};
  const sim::PlannerOptions& po = planner.options().planner;
  add_rollout_set(j, r, po.rollouts, po.max_rollouts);
  if (q.has_observed_start) {
    j["observed_start"] = q.observed_start;
    j["executing"] = tool_action_json(q.executing);
  }
  if (r.has_prediction) j["predicted"] = r.predicted;
  return j;
}

std::string hash_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path + " to hash it");
  std::uint64_t hash = 0xcbf29ce484222325ULL;  // FNV-1a 64-bit offset basis
  char buffer[1 << 16];
  while (in) {
    in.read(buffer, sizeof buffer);
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      hash ^= static_cast<unsigned char>(buffer[i]);
      hash *= 0x100000001b3ULL;  // FNV prime
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(hash));
  return std::string("fnv1a64:") + hex;
}

DaemonRecording::DaemonRecording(const DaemonRecordingOptions& options) {
  std::error_code ec;
  std::filesystem::create_directories(options.sessions_dir, ec);
  if (ec)
    throw recording::SessionError("cannot create the sessions directory " + options.sessions_dir +
                                  ": " + ec.message());
  recording::RecorderOptions ro;
  ro.directory = (std::filesystem::path(options.sessions_dir) / session_name()).string();
  ro.info.config_text = read_text(options.config_path);
  ro.info.overrides = options.overrides;
  ro.info.model_hash =
      options.heuristic == "scripted" ? std::string("scripted") : hash_file(options.heuristic);
  ro.info.software_version = heuristic::source_revision();
  ro.info.can_log = true;
  ro.clock = options.clock;
  recorder_ = std::make_unique<recording::SessionRecorder>(ro);
  // Control thread: one record per cycle (about 400 bytes); 4096 slots are 16 s at 250 Hz.
  control_ = &recorder_->add_producer({"control", rt::kCycleTelemetryBytes, 4096});
  // Cell thread: scenes (a few kB) and decisions with their root scene.
  cell_ = &recorder_->add_producer({"cell", 64 * 1024, 256});
  // Perception thread: JPEG frames of the noisy 640x480 image are 60..200 kB; 32 slots are a
  // second at 30 Hz. Its perception records go through the same producer (one thread).
  camera_ = &recorder_->add_producer({"camera", 512 * 1024, 32});
  shared_ = &recorder_->add_producer({"daemon", 16 * 1024, 256});
  // DDS thread: published samples (a decision with its predicted scenes is a few kB).
  dds_ = &recorder_->add_producer({"dds", 64 * 1024, 256});
  // The schema of the dds stream's samples first, so the stream describes itself.
  (void)shared_->try_record(recording::Stream::kDds, recording::kDdsIdlType, hal::dds::cell_idl());
  telemetry_ = std::make_unique<rt::CycleTelemetryRecorder>(*control_);
}

DaemonRecording::~DaemonRecording() {
  stop();
}

void DaemonRecording::record_json(recording::SessionRecorder::Producer& producer,
                                  recording::Stream stream, std::uint16_t type,
                                  const nlohmann::json& payload) {
  const std::string text = payload.dump();
  (void)producer.try_record(stream, type, text);  // refused: counted, noted in the session
}

void DaemonRecording::dds_sample(hal::dds::TopicKind kind, const std::string& cdr) {
  if (stopped_) return;
  std::uint16_t type = 0;
  switch (kind) {
    case hal::dds::TopicKind::kScene:
      type = recording::kDdsSceneStateType;
      break;
    case hal::dds::TopicKind::kDecision:
      type = recording::kDdsPlannerDecisionType;
      break;
    case hal::dds::TopicKind::kTelemetry:
      type = recording::kDdsArmTelemetryType;
      break;
    case hal::dds::TopicKind::kCommand:
      type = recording::kDdsCommandType;
      break;
    case hal::dds::TopicKind::kHealth:
      type = recording::kDdsHealthType;
      break;
  }
  (void)dds_->try_record(recording::Stream::kDds, type, cdr);  // refused: counted
}

void DaemonRecording::scene(std::int64_t stamp_ns, const scene::SceneState& scene,
                            const std::optional<FrameStamp>& frame) {
  if (stopped_) return;
  nlohmann::json j = scene;
  j["t_ns"] = stamp_ns;
  if (frame) {
    j["frame"] = frame->sequence;
    j["capture_ns"] = frame->capture_ns;
    j["perceived_ns"] = frame->perceived_ns;
  }
  record_json(*cell_, recording::Stream::kScene, recording::kSceneStateType, j);
}

void DaemonRecording::stages(const nlohmann::json& stages) {
  if (stopped_) return;
  record_json(*cell_, recording::Stream::kDecision, recording::kStageTimingType, stages);
}

void DaemonRecording::stage_summary(const nlohmann::json& summary) {
  if (stopped_) return;
  record_json(*cell_, recording::Stream::kDecision, recording::kStageSummaryType, summary);
}

void DaemonRecording::decision(const nlohmann::json& decision) {
  if (stopped_) return;
  record_json(*cell_, recording::Stream::kDecision, recording::kDecisionType, decision);
}

void DaemonRecording::camera_frame(const hal::camera::Frame& frame) {
  if (stopped_ || frame.image.empty()) return;
  if (!cv::imencode(".jpg", frame.image, jpeg_, {cv::IMWRITE_JPEG_QUALITY, kCameraJpegQuality}))
    return;
  const recording::CameraFrameHeader header{frame.sequence, frame.capture_ns,
                                            static_cast<std::uint32_t>(frame.image.cols),
                                            static_cast<std::uint32_t>(frame.image.rows)};
  (void)camera_->try_record_camera(
      recording::kCameraJpegType, header,
      std::string_view(reinterpret_cast<const char*>(jpeg_.data()), jpeg_.size()));
}

void DaemonRecording::perception(const hal::perception::ObservedScene& seen, std::int64_t done_ns) {
  if (stopped_) return;
  nlohmann::json objects = nlohmann::json::array();
  for (std::size_t i = 0; i < seen.scene.objects.size(); ++i) {
    const scene::SceneObject& o = seen.scene.objects[i];
    objects.push_back({{"id", o.id},
                       {"x", o.x},
                       {"y", o.y},
                       {"yaw", o.yaw},
                       {"confidence", i < seen.confidence.size() ? seen.confidence[i] : 0.0}});
  }
  nlohmann::json problems = nlohmann::json::array();
  for (const hal::perception::PerceptionProblem& p : seen.problems)
    problems.push_back({{"kind", hal::perception::to_string(p.kind)},
                        {"marker", p.marker_id},
                        {"detail", p.detail}});
  record_json(*camera_, recording::Stream::kScene, recording::kPerceptionType,
              {{"frame", seen.sequence},
               {"capture_ns", seen.capture_ns},
               {"t_ns", done_ns},
               {"trustworthy", seen.trustworthy()},
               {"table_reprojection_px", seen.table_reprojection_px},
               {"objects", std::move(objects)},
               {"problems", std::move(problems)}});
}

void DaemonRecording::command(const std::string& origin, const nlohmann::json& request,
                              const nlohmann::json& reply) {
  std::lock_guard<std::mutex> lock(shared_mutex_);
  if (stopped_) return;
  record_json(*shared_, recording::Stream::kCommand, recording::kCommandType,
              {{"kind", "request"}, {"origin", origin}, {"request", request}, {"reply", reply}});
}

void DaemonRecording::event(const std::string& kind, const std::string& message,
                            const nlohmann::json& fields) {
  std::lock_guard<std::mutex> lock(shared_mutex_);
  if (stopped_) return;
  nlohmann::json j = fields.is_object() ? fields : nlohmann::json::object();
  j["kind"] = kind;
  j["message"] = message;
  record_json(*shared_, recording::Stream::kEvents, recording::kEventType, j);
}

void DaemonRecording::stop() {
  {
    std::lock_guard<std::mutex> lock(shared_mutex_);
    if (stopped_.exchange(true)) return;
  }
  telemetry_->set_enabled(false);
  recorder_->stop();
}

}  // namespace rhp::app
