#pragma once
// The daemon's side of the cell on DDS: it publishes the observed scene, the planner's
// decisions, the arm's telemetry and the health of its components, and takes the operators'
// commands.
//
// Contract:
//  - publish_*: convert and write one sample without waiting for readers: every topic the
//    bridge writes keeps only its latest samples (KEEP_LAST), so a slow or absent reader cannot
//    fill the writer's history; Cyclone's flow control (bounded by the QoS' 100 ms
//    max_blocking_time) engages only above hundreds of kB unacknowledged, which histories this
//    small never hold. They allocate and lock inside Cyclone: call them from a non-real-time
//    thread, never from the control loop. The sequence number of each topic is stamped here (+1 per
//    call); the caller's `sequence` field is ignored. A failure comes back as DdsResult.
//  - take_commands: every command received since the last call, in order, each either accepted
//    (valid for this cell) or rejected with the reason. Nothing is dropped silently: a command
//    for another cell, an empty issuer, id 0, an unknown kind, a start whose region is not
//    finite or outside the limits, a malformed sample are all reported as rejected.
//  - Construction throws DdsError (participant, topics, writers, reader), e.g. a security
//    configuration the plugins refuse, or a permissions document that does not allow the daemon
//    to publish one of its topics.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rhp/hal/dds/cell_messages.h"
#include "rhp/hal/dds/conversion.h"
#include "rhp/hal/dds/dds_config.h"
#include "rhp/hal/dds/entities.h"

namespace rhp::hal::dds {

/// Limits on a `start` command's target region (table frame, m): the centre within
/// +-centre_limit_m on both axes, the radius in [min_radius_m, max_radius_m].
struct CommandLimits {
  double centre_limit_m = 0.3;
  double min_radius_m = 0.005;
  double max_radius_m = 0.3;
};

struct ReceivedCommand {
  CommandSample command;
  bool accepted = false;
  std::string rejection;  ///< why it was refused (empty if accepted)
};

/// Checks `command` for the cell `cell_id`; returns the reason it is refused, or "" if valid.
[[nodiscard]] std::string validate_command(const CommandSample& command, const std::string& cell_id,
                                           const CommandLimits& limits);

class CellBridge {
 public:
  explicit CellBridge(const DdsSettings& settings, const CommandLimits& limits = {});

  [[nodiscard]] DdsResult publish_scene(std::int64_t stamp_ns, const scene::SceneState& scene);
  [[nodiscard]] DdsResult publish_decision(DecisionSample decision);
  [[nodiscard]] DdsResult publish_telemetry(TelemetrySample telemetry);
  [[nodiscard]] DdsResult publish_health(HealthSample health);

  /// The commands received since the last call (see the contract above). A failing dds_take is
  /// reported as one rejected entry whose rejection names the call.
  [[nodiscard]] std::vector<ReceivedCommand> take_commands();
  /// Blocks until a command is available or `timeout_ns` passes.
  [[nodiscard]] bool wait_for_command(std::int64_t timeout_ns) const {
    return commands_.wait(timeout_ns);
  }

  /// Readers currently matched by the bridge's writer of `kind` (Command: 0, the bridge reads it).
  [[nodiscard]] std::uint32_t matched_readers(TopicKind kind) const;

  /// Called after each sample a publish_* wrote, on the publishing thread, with the sample's
  /// stamp and the sample as CDR (to_cdr: what went on the wire): what a recording keeps of the
  /// DDS traffic. Set it before publishing starts; empty: none.
  using PublishedObserver =
      std::function<void(TopicKind kind, std::int64_t stamp_ns, const std::string& cdr)>;
  void set_published_observer(PublishedObserver observer) { observer_ = std::move(observer); }

  [[nodiscard]] Participant& participant() noexcept { return participant_; }
  [[nodiscard]] const std::string& cell_id() const noexcept { return settings_.cell_id; }

 private:
  DdsSettings settings_;
  CommandLimits limits_;
  Participant participant_;
  Publication<SceneSample> scenes_;
  Publication<DecisionSample> decisions_;
  Publication<TelemetrySample> telemetry_;
  Publication<HealthSample> health_;
  Subscription<CommandSample> commands_;
  SceneSample scene_scratch_;
  std::uint64_t scene_sequence_ = 0;
  std::uint64_t decision_sequence_ = 0;
  std::uint64_t telemetry_sequence_ = 0;
  std::uint64_t health_sequence_ = 0;
  PublishedObserver observer_;
  template <class Sample>
  DdsResult published(Publication<Sample>& publication, std::int64_t stamp_ns, DdsResult result);
};

}  // namespace rhp::hal::dds
