#include "rhp/app/daemon_dds.h"

#include <algorithm>
#include <chrono>

#include "rhp/hal/arm/arm_model.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/lockfree/clock.h"

namespace rhp::app {
namespace {

constexpr std::int64_t kTelemetryPeriodNs = 100'000'000;  // 10 Hz
constexpr std::int64_t kHealthPeriodNs = 1'000'000'000;   // and on every change
constexpr std::size_t kMaxQueuedDecisions = 32;           // a stalled bridge keeps the newest

}  // namespace

void LiveLoopStats::on_cycle_end(const rt::CycleContext& context,
                                 const rt::ArmSnapshot& snapshot) noexcept {
  cycles_.fetch_add(1, std::memory_order_relaxed);
  if (context.skipped_before > 0) {
    overruns_.fetch_add(1, std::memory_order_relaxed);
    skipped_.fetch_add(context.skipped_before, std::memory_order_relaxed);
  }
  const std::int64_t latency = std::max<std::int64_t>(0, context.wake_ns - context.deadline_ns);
  if (latency > max_latency_ns_.load(std::memory_order_relaxed))
    max_latency_ns_.store(latency, std::memory_order_relaxed);  // one writer: no lost maximum
  // The smallest b with latency < 2^b: the bit width of the latency, capped at the last bucket.
  const int width =
      latency == 0 ? 0 : 64 - __builtin_clzll(static_cast<unsigned long long>(latency));
  const int bucket = std::min(width, kBuckets - 1);
  buckets_[bucket].fetch_add(1, std::memory_order_relaxed);
  if (next_ != nullptr) next_->on_cycle_end(context, snapshot);
}

hal::dds::LoopTelemetry LiveLoopStats::read() const noexcept {
  hal::dds::LoopTelemetry t;
  t.cycles = cycles_.load(std::memory_order_relaxed);
  t.overruns = overruns_.load(std::memory_order_relaxed);
  t.missed_cycles = skipped_.load(std::memory_order_relaxed);
  t.jitter_max_us = static_cast<double>(max_latency_ns_.load(std::memory_order_relaxed)) / 1e3;
  std::uint64_t counts[kBuckets];
  std::uint64_t total = 0;
  for (int b = 0; b < kBuckets; ++b)
    total += counts[b] = buckets_[b].load(std::memory_order_relaxed);
  // Wake-up latency quantiles (the "period" fields of the telemetry type): the upper edge of
  // the bucket holding the quantile.
  const auto quantile_us = [&](double q) {
    if (total == 0) return 0.0;
    const auto rank = static_cast<std::uint64_t>(q * static_cast<double>(total - 1));
    std::uint64_t seen = 0;
    for (int b = 0; b < kBuckets; ++b) {
      seen += counts[b];
      if (seen > rank) return static_cast<double>(std::int64_t{1} << b) / 1e3;
    }
    return static_cast<double>(std::int64_t{1} << (kBuckets - 1)) / 1e3;
  };
  t.period_p50_us = quantile_us(0.5);
  t.period_p99_us = quantile_us(0.99);
  t.period_max_us = t.jitter_max_us;
  return t;
}

DaemonDds::DaemonDds(const hal::dds::DdsSettings& settings, const hal::dds::CommandLimits& limits,
                     Handler handle, Log log, const LiveLoopStats* loop,
                     hal::dds::CellBridge::PublishedObserver on_published)
    : bridge_(settings, limits),
      handle_(std::move(handle)),
      log_(std::move(log)),
      loop_(loop),
      on_published_(std::move(on_published)),
      thread_([this] { run(); }) {}

DaemonDds::~DaemonDds() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void DaemonDds::scene(std::int64_t stamp_ns, const scene::SceneState& scene) {
  std::lock_guard<std::mutex> lock(mutex_);
  hal::dds::SceneSample s;
  s.stamp_ns = stamp_ns;
  s.scene = scene;
  scene_ = std::move(s);
  wake_.notify_all();
}

void DaemonDds::decision(hal::dds::DecisionSample decision) {
  std::lock_guard<std::mutex> lock(mutex_);
  decisions_.push_back(std::move(decision));
  while (decisions_.size() > kMaxQueuedDecisions) decisions_.pop_front();
  wake_.notify_all();
}

void DaemonDds::telemetry(std::int64_t stamp_ns, const rt::ArmSnapshot& snapshot) {
  std::lock_guard<std::mutex> lock(mutex_);
  telemetry_ = std::make_pair(stamp_ns, snapshot);
}

void DaemonDds::health(const std::string& component, hal::dds::HealthLevel level,
                       const std::string& detail) {
  std::lock_guard<std::mutex> lock(mutex_);
  HealthState& h = health_[component];
  if (h.sample.component != component || h.sample.level != level || h.sample.detail != detail) {
    h.sample.component = component;
    h.sample.level = level;
    h.sample.detail = detail.substr(0, hal::dds::kMaxTextLength);
    h.changed = true;
    wake_.notify_all();
  }
}

void DaemonDds::run() {
  // Set here, on the only thread that publishes, before its first sample.
  if (on_published_) bridge_.set_published_observer(on_published_);
  const lockfree::Clock& clock = lockfree::monotonic_clock();
  std::int64_t next_telemetry = clock.now_ns();
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_) {
    lock.unlock();
    take_commands();
    const std::int64_t now = clock.now_ns();
    lock.lock();
    const bool telemetry_due = now >= next_telemetry;
    if (telemetry_due) next_telemetry = now + kTelemetryPeriodNs;
    // Copy out under the lock, publish without it (a DDS write may take a while).
    std::optional<hal::dds::SceneSample> scene;
    scene.swap(scene_);
    std::deque<hal::dds::DecisionSample> decisions;
    decisions.swap(decisions_);
    std::optional<std::pair<std::int64_t, rt::ArmSnapshot>> telemetry;
    if (telemetry_due) telemetry = telemetry_;
    std::vector<hal::dds::HealthSample> health;
    for (auto& [name, h] : health_) {
      if (h.changed || now - h.published_ns >= kHealthPeriodNs) {
        h.changed = false;
        h.published_ns = now;
        hal::dds::HealthSample s = h.sample;
        s.stamp_ns = now;
        health.push_back(std::move(s));
      }
    }
    lock.unlock();
    auto check = [&](const hal::dds::DdsResult& r, const char* what) {
      if (r.ok()) return;
      // The first failure of a run and then every hundredth: a dead network must not flood
      // the log.
      if (publish_failures_++ % 100 == 0)
        log_(DaemonLogLevel::kWarn, std::string("dds: publishing ") + what + ": " + r.message);
    };
    if (scene) check(bridge_.publish_scene(scene->stamp_ns, scene->scene), "SceneState");
    for (hal::dds::DecisionSample& d : decisions)
      check(bridge_.publish_decision(std::move(d)), "PlannerDecision");
    if (telemetry) {
      hal::dds::TelemetrySample t;
      t.stamp_ns = telemetry->first;
      const rt::ArmSnapshot& s = telemetry->second;
      for (std::size_t j = 0; j < hal::arm::kJointCount; ++j) {
        hal::dds::JointTelemetry jt;
        jt.name = hal::arm::kJointNames[j];
        jt.position = s.measured[j];
        jt.target = s.setpoint[j];
        jt.drive_state = hal::canopen::to_string(s.states[j]);
        jt.fault = s.states[j] == hal::canopen::Cia402State::kFault ||
                   s.states[j] == hal::canopen::Cia402State::kFaultReactionActive;
        t.joints.push_back(std::move(jt));
      }
      if (loop_ != nullptr) t.loop = loop_->read();
      check(bridge_.publish_telemetry(std::move(t)), "ArmTelemetry");
    }
    for (hal::dds::HealthSample& h : health) check(bridge_.publish_health(std::move(h)), "Health");
    lock.lock();
    if (stop_) break;
    // Commands are polled every 20 ms (a command waits at most that long).
    wake_.wait_for(lock, std::chrono::milliseconds(20));
  }
}

void DaemonDds::take_commands() {
  for (const hal::dds::ReceivedCommand& rc : bridge_.take_commands()) {
    const hal::dds::CommandSample& c = rc.command;
    const std::string who = c.issuer + " #" + std::to_string(c.command_id);
    if (!rc.accepted) {
      log_(DaemonLogLevel::kWarn, "dds: command from " + who + " rejected: " + rc.rejection);
      continue;
    }
    nlohmann::json request = {{"command", hal::dds::to_string(c.kind)}};
    if (c.kind == hal::dds::CommandKind::kStart)
      request["region"] = {{"x", c.region_x}, {"y", c.region_y}, {"radius", c.region_radius}};
    nlohmann::json reply;
    try {
      reply = handle_(request);
    } catch (const std::exception& e) {
      reply = {{"ok", false}, {"error", e.what()}};
    }
    const bool ok = reply.value("ok", false);
    log_(ok ? DaemonLogLevel::kInfo : DaemonLogLevel::kWarn,
         "dds: " + request["command"].get<std::string>() + " from " + who + ": " +
             (ok ? std::string("accepted") : "refused: " + reply.value("error", std::string())));
  }
}

}  // namespace rhp::app
