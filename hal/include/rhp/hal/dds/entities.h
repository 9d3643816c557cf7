#pragma once
// RAII over the Cyclone DDS C API: a participant in its own domain instance, topics, readers and
// writers of the cell's IDL types, and the QoS of each topic.
//
// Errors: a failing C call throws DdsError at set-up (constructors) naming the call and the
// dds_strretcode text; the cyclic calls (write, take) return DdsResult instead of throwing, so a
// caller in a loop decides what a failure means. Every entity is deleted by its owner's
// destructor; deleting a participant deletes what it created, so owners are declared after the
// participant they use (C++ destroys them first).
//
// Threads: Cyclone's calls are thread-safe; one Writer or Reader object is used by one thread.

#include <dds/dds.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "rhp/hal/dds/dds_config.h"

namespace rhp::hal::dds {

/// A failed Cyclone DDS call: "<call>: <dds_strretcode text> (<code>)[: <context>]".
class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& call, dds_return_t code, const std::string& context = {});
  [[nodiscard]] dds_return_t code() const noexcept { return code_; }

 private:
  dds_return_t code_;
};

/// Throws DdsError if `result` is negative; returns it otherwise (entity handles, counts).
dds_return_t check_dds(dds_return_t result, const char* call, const std::string& context = {});

/// The outcome of a cyclic call: ok, or the call and its dds_strretcode text.
struct DdsResult {
  dds_return_t code = DDS_RETCODE_OK;
  std::string message;  ///< empty when ok
  [[nodiscard]] bool ok() const noexcept { return code >= 0; }
  static DdsResult from(dds_return_t code, const char* call);
};

/// An owned entity handle (dds_delete on destruction). Move-only.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) noexcept : handle_(handle) {}
  Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}
  Entity& operator=(Entity&& other) noexcept;
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  ~Entity();
  [[nodiscard]] dds_entity_t get() const noexcept { return handle_; }

 private:
  dds_entity_t handle_ = 0;
};

/// The cell's topics. Each has one QoS (qos_for) used by its writers and readers alike.
enum class TopicKind : std::uint8_t { kScene, kDecision, kTelemetry, kCommand, kHealth };
[[nodiscard]] const char* topic_name(TopicKind kind) noexcept;
/// The topic named `name` ("SceneState", "PlannerDecision", "ArmTelemetry", "Command",
/// "Health"); throws std::invalid_argument listing the names otherwise.
[[nodiscard]] TopicKind topic_from_name(const std::string& name);
/// Names of all topics, in TopicKind order.
[[nodiscard]] const std::vector<std::string>& topic_names();

/// The IDL of the cell's types (hal/dds/rhp_cell.idl), verbatim: the schema of a recording's
/// or an export's samples ("omgidl" in MCAP).
[[nodiscard]] const char* cell_idl() noexcept;
/// The IDL type of a topic's samples, e.g. "rhp_dds::SceneState".
[[nodiscard]] const char* idl_type_name(TopicKind kind) noexcept;
/// One sample of `kind` (its idlc-generated C struct) as CDR, as Cyclone puts these final types on
/// the wire: the 4-byte encapsulation header CDR_LE (00 01 00 0p), then the XCDR version 1
/// little-endian body (dds_stream_writeLE over the type's marshalling ops) padded with p zero
/// bytes to a multiple of 4.
[[nodiscard]] std::string to_cdr(TopicKind kind, const void* sample);

/// A new QoS object for `kind` (the caller deletes it with dds_delete_qos). The reasons for each
/// choice are at its definition (entities.cpp).
[[nodiscard]] dds_qos_t* qos_for(TopicKind kind);

/// A process-unique local domain id for a wire domain (see Participant), released on
/// destruction.
class LocalDomain {
 public:
  explicit LocalDomain(int wire_domain);
  LocalDomain(const LocalDomain&) = delete;
  LocalDomain& operator=(const LocalDomain&) = delete;
  ~LocalDomain();
  [[nodiscard]] dds_domainid_t id() const noexcept { return id_; }

 private:
  dds_domainid_t id_;
};

/// A domain participant on `settings` (interface, peers, security). It lives in its own
/// in-process domain instance mapped to settings.domain_id on the wire (ExternalDomainId), so
/// one process can hold participants with different identities. The local id is the wire id for
/// the first participant of that domain in the process (a daemon's only participant), else a free
/// id of 0..230: DDS Security checks the local id against the governance and permissions
/// domains (so documents for several secure participants in one process cover 0..230). Throws
/// DdsError (a refused security configuration: "dds_create_participant", with Cyclone's reason on
/// stderr).
class Participant {
 public:
  explicit Participant(const DdsSettings& settings);
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  [[nodiscard]] dds_entity_t handle() const noexcept { return participant_.get(); }
  [[nodiscard]] const DdsSettings& settings() const noexcept { return settings_; }
  /// The topic of `kind` in this participant (created on first use, then shared).
  [[nodiscard]] dds_entity_t topic(TopicKind kind);

 private:
  DdsSettings settings_;
  LocalDomain local_domain_;  // released last: after the domain instance is deleted
  Entity domain_;
  Entity participant_;
  dds_entity_t topics_[5] = {0, 0, 0, 0, 0};
};

/// A writer of the topic of `kind` with its QoS.
class RawWriter {
 public:
  RawWriter(Participant& participant, TopicKind kind);
  /// dds_write of one IDL sample; never blocks on history (KEEP_LAST) except Command (KEEP_ALL,
  /// bounded by the QoS' max_blocking_time).
  [[nodiscard]] DdsResult write(const void* sample) const;
  /// Readers currently matched (publication_matched status).
  [[nodiscard]] std::uint32_t matched_readers() const;
  [[nodiscard]] dds_entity_t handle() const noexcept { return writer_.get(); }

 private:
  Entity writer_;
};

/// A reader of the topic of `kind` with its QoS, and a waitset on its data.
class RawReader {
 public:
  RawReader(Participant& participant, TopicKind kind);
  /// Takes every available sample and calls `visit(const void* sample)` for each one that holds
  /// data (not a disposal), in order. The samples are loaned: valid only during the call.
  template <class Visit>
  DdsResult take(Visit&& visit) const {
    constexpr std::size_t kBatch = 32;
    for (;;) {
      void* samples[kBatch] = {};
      dds_sample_info_t infos[kBatch];
      const dds_return_t n = dds_take(reader_.get(), samples, infos, kBatch, kBatch);
      if (n < 0) return DdsResult::from(n, "dds_take");
      for (dds_return_t i = 0; i < n; ++i) {
        if (infos[i].valid_data) visit(static_cast<const void*>(samples[i]));
      }
      if (n > 0) dds_return_loan(reader_.get(), samples, n);
      if (n < static_cast<dds_return_t>(kBatch)) return {};
    }
  }
  /// Blocks until data is available or `timeout_ns` passes; true if data is available.
  [[nodiscard]] bool wait(std::int64_t timeout_ns) const;
  /// Writers currently matched (subscription_matched status).
  [[nodiscard]] std::uint32_t matched_writers() const;
  [[nodiscard]] dds_entity_t handle() const noexcept { return reader_.get(); }

 private:
  Entity reader_;
  Entity waitset_;
  dds_entity_t condition_ = 0;
};

}  // namespace rhp::hal::dds
