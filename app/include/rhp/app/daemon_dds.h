#pragma once
// rhpd on DDS (hal/dds/cell_bridge.h; the topics and their QoS are documented there): the cell
// publishes its observed scene, every delivered decision, the arm's telemetry (10 Hz) and the
// health of its components (on every change and every second), and takes operators' commands.
// A command is handed to the daemon's command handler exactly like a request on the control
// socket ({"command": "start", "region": {...}}, "stop", "pause"); a command the bridge rejects
// (another cell, a bad region, ...) and one the daemon refuses are both logged with the reason.
//
// Threads: one thread of its own does every DDS call (never the control thread). scene(),
// decision(), telemetry() and health() may be called from any thread: they copy into a slot
// or a short queue under a mutex and return; the thread publishes at its own pace.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "rhp/app/daemon_config.h"
#include "rhp/hal/dds/cell_bridge.h"
#include "rhp/rt/arm_controller.h"

namespace rhp::app {

/// Live statistics of the control loop for telemetry, kept on the control thread without
/// allocation or locks (relaxed atomics; a reader sees each counter individually current).
/// Wake-up latency quantiles come from power-of-two buckets (an upper bound within 2x).
class LiveLoopStats final : public rt::CycleObserver {
 public:
  /// `next`: another observer called after this one (e.g. the session's telemetry), or nullptr.
  explicit LiveLoopStats(rt::CycleObserver* next = nullptr) : next_(next) {}
  void on_cycle_end(const rt::CycleContext& context,
                    const rt::ArmSnapshot& snapshot) noexcept override;
  /// Any thread.
  [[nodiscard]] hal::dds::LoopTelemetry read() const noexcept;

 private:
  static constexpr int kBuckets = 40;  ///< bucket b: latency < 2^b ns
  rt::CycleObserver* next_;
  std::atomic<std::uint64_t> cycles_{0};
  std::atomic<std::uint64_t> overruns_{0};  ///< cycles after which periods were skipped
  std::atomic<std::uint64_t> skipped_{0};
  std::atomic<std::int64_t> max_latency_ns_{0};
  std::atomic<std::uint64_t> buckets_[kBuckets] = {};
};

class DaemonDds {
 public:
  using Handler = std::function<nlohmann::json(const nlohmann::json&)>;
  using Log = std::function<void(DaemonLogLevel, const std::string&)>;

  /// Opens the participant, topics and the command reader (throws hal::dds::DdsError) and
  /// starts the thread. `handle` runs commands (on this class's thread); `loop` (may be
  /// nullptr) supplies the telemetry's loop statistics.
  /// `on_published` (may be empty) sees every sample written, as CDR (a recording keeps them).
  DaemonDds(const hal::dds::DdsSettings& settings, const hal::dds::CommandLimits& limits,
            Handler handle, Log log, const LiveLoopStats* loop,
            hal::dds::CellBridge::PublishedObserver on_published = {});
  ~DaemonDds();  ///< stops and joins the thread
  DaemonDds(const DaemonDds&) = delete;
  DaemonDds& operator=(const DaemonDds&) = delete;

  void scene(std::int64_t stamp_ns, const scene::SceneState& scene);
  void decision(hal::dds::DecisionSample decision);
  void telemetry(std::int64_t stamp_ns, const rt::ArmSnapshot& snapshot);
  /// A component's state; published when it changes and every second.
  void health(const std::string& component, hal::dds::HealthLevel level, const std::string& detail);

 private:
  void run();
  void publish_pending(std::int64_t now_ns);
  void take_commands();

  hal::dds::CellBridge bridge_;
  Handler handle_;
  Log log_;
  const LiveLoopStats* loop_;
  hal::dds::CellBridge::PublishedObserver on_published_;

  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::optional<hal::dds::SceneSample> scene_;  ///< newest, not yet published
  std::deque<hal::dds::DecisionSample> decisions_;
  std::optional<std::pair<std::int64_t, rt::ArmSnapshot>> telemetry_;
  struct HealthState {
    hal::dds::HealthSample sample;
    bool changed = true;
    std::int64_t published_ns = 0;
  };
  std::map<std::string, HealthState> health_;
  std::uint64_t publish_failures_ = 0;
  std::thread thread_;  ///< last: starts after every member above exists
};

}  // namespace rhp::app
