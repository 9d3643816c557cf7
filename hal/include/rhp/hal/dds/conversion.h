#pragma once
// Conversion between the cell's C++ messages (cell_messages.h) and the IDL types that idlc
// generates from hal/dds/rhp_cell.idl (rhp_cell.h, C structs). Lossless for every field both
// carry: each double, integer, flag and string goes over unchanged.
//
// to_wire: fills a Wire holder whose IDL sample points into the holder's own buffers (no DDS
// allocation; the holder must outlive the write). It throws std::invalid_argument naming the
// field if a string is longer than its IDL bound. from_wire: a C++ value from a received
// sample; throws std::invalid_argument naming the field for an enum value outside the IDL's
// range (a peer with another version of the types, or a corrupted sample).

#include <vector>

#include "rhp/hal/dds/cell_messages.h"
#include "rhp/hal/dds/entities.h"
#include "rhp_cell.h"

namespace rhp::hal::dds {

/// Wire form of a SceneSample. Not copyable: `sample` points into `objects`.
struct WireScene {
  rhp_dds_SceneState sample{};
  std::vector<rhp_dds_SceneObject> objects;
  WireScene() = default;
  WireScene(const WireScene&) = delete;
  WireScene& operator=(const WireScene&) = delete;
};
/// Wire form of a DecisionSample. Not copyable: `sample` points into the vectors.
struct WireDecision {
  rhp_dds_PlannerDecision sample{};
  std::vector<rhp_dds_Scene> predicted;
  std::vector<std::vector<rhp_dds_SceneObject>> predicted_objects;
  WireDecision() = default;
  WireDecision(const WireDecision&) = delete;
  WireDecision& operator=(const WireDecision&) = delete;
};
/// Wire form of a TelemetrySample. Not copyable: `sample` points into `joints`.
struct WireTelemetry {
  rhp_dds_ArmTelemetry sample{};
  std::vector<rhp_dds_JointState> joints;
  WireTelemetry() = default;
  WireTelemetry(const WireTelemetry&) = delete;
  WireTelemetry& operator=(const WireTelemetry&) = delete;
};
struct WireCommand {
  rhp_dds_Command sample{};
};
struct WireHealth {
  rhp_dds_Health sample{};
};

void to_wire(const SceneSample& in, WireScene& out);
void to_wire(const DecisionSample& in, WireDecision& out);
void to_wire(const TelemetrySample& in, WireTelemetry& out);
void to_wire(const CommandSample& in, WireCommand& out);
void to_wire(const HealthSample& in, WireHealth& out);

[[nodiscard]] SceneSample from_wire(const rhp_dds_SceneState& in);
[[nodiscard]] DecisionSample from_wire(const rhp_dds_PlannerDecision& in);
[[nodiscard]] TelemetrySample from_wire(const rhp_dds_ArmTelemetry& in);
[[nodiscard]] CommandSample from_wire(const rhp_dds_Command& in);
[[nodiscard]] HealthSample from_wire(const rhp_dds_Health& in);

/// The scene part alone (SceneState's `scene`, a decision's predicted scenes).
void scene_to_wire(const scene::SceneState& in, rhp_dds_Scene& out,
                   std::vector<rhp_dds_SceneObject>& object_storage);
[[nodiscard]] scene::SceneState scene_from_wire(const rhp_dds_Scene& in);

/// Message type -> wire holder, IDL type and topic.
template <class Sample>
struct WireTraits;
template <>
struct WireTraits<SceneSample> {
  using Holder = WireScene;
  using Wire = rhp_dds_SceneState;
  static constexpr TopicKind kTopic = TopicKind::kScene;
};
template <>
struct WireTraits<DecisionSample> {
  using Holder = WireDecision;
  using Wire = rhp_dds_PlannerDecision;
  static constexpr TopicKind kTopic = TopicKind::kDecision;
};
template <>
struct WireTraits<TelemetrySample> {
  using Holder = WireTelemetry;
  using Wire = rhp_dds_ArmTelemetry;
  static constexpr TopicKind kTopic = TopicKind::kTelemetry;
};
template <>
struct WireTraits<CommandSample> {
  using Holder = WireCommand;
  using Wire = rhp_dds_Command;
  static constexpr TopicKind kTopic = TopicKind::kCommand;
};
template <>
struct WireTraits<HealthSample> {
  using Holder = WireHealth;
  using Wire = rhp_dds_Health;
  static constexpr TopicKind kTopic = TopicKind::kHealth;
};

/// A typed writer: converts and writes. Throws DdsError at construction.
template <class Sample>
class Publication {
 public:
  explicit Publication(Participant& participant)
      : writer_(participant, WireTraits<Sample>::kTopic) {}
  /// Converts and writes `sample`. A string over its bound is refused (not written), reported as
  /// DDS_RETCODE_BAD_PARAMETER with the field's name.
  [[nodiscard]] DdsResult publish(const Sample& sample) {
    try {
      to_wire(sample, holder_);
    } catch (const std::invalid_argument& e) {
      return {DDS_RETCODE_BAD_PARAMETER, e.what()};
    }
    return writer_.write(&holder_.sample);
  }
  [[nodiscard]] const RawWriter& writer() const noexcept { return writer_; }
  /// The wire form of the sample last given to publish() (valid until the next call).
  [[nodiscard]] const void* last_wire() const noexcept { return &holder_.sample; }

 private:
  RawWriter writer_;
  typename WireTraits<Sample>::Holder holder_;
};

/// What one take() got: the samples, and for each received sample that could not be converted,
/// the reason.
template <class Sample>
struct Taken {
  std::vector<Sample> samples;
  std::vector<std::string> malformed;
  DdsResult status;
};

/// A typed reader. Throws DdsError at construction.
template <class Sample>
class Subscription {
 public:
  explicit Subscription(Participant& participant)
      : reader_(participant, WireTraits<Sample>::kTopic) {}
  [[nodiscard]] Taken<Sample> take() const {
    Taken<Sample> taken;
    taken.status = reader_.take([&taken](const void* raw) {
      try {
        taken.samples.push_back(
            from_wire(*static_cast<const typename WireTraits<Sample>::Wire*>(raw)));
      } catch (const std::invalid_argument& e) {
        taken.malformed.emplace_back(e.what());
      }
    });
    return taken;
  }
  [[nodiscard]] bool wait(std::int64_t timeout_ns) const { return reader_.wait(timeout_ns); }
  [[nodiscard]] const RawReader& reader() const noexcept { return reader_; }

 private:
  RawReader reader_;
};

}  // namespace rhp::hal::dds
