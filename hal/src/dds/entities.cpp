#include "rhp/hal/dds/entities.h"

#include <dds/ddsi/ddsi_cdrstream.h>

#include <mutex>
#include <set>

#include "rhp_cell.h"
#include "rhp_cell_idl_text.h"

namespace rhp::hal::dds {
namespace {

std::string describe(const std::string& call, dds_return_t code, const std::string& context) {
  std::string text = call + ": " + dds_strretcode(code) + " (" + std::to_string(code) + ")";
  if (!context.empty()) text += ": " + context;
  return text;
}

/// Local (in-process) domain ids in use by Participants. Each participant gets its own domain
/// instance so that it can have its own configuration (security identity); the wire domain is
/// the configuration's ExternalDomainId. DDS Security's access control checks the *local* id
/// against the governance and permissions domains, and Cyclone's governance parser accepts ids
/// 0..230 only: the first participant of a wire domain in a process takes the wire id itself,
/// a further one the highest free id of 0..230 (covered by documents for all domains).
std::mutex local_domains_mutex;
std::set<dds_domainid_t> local_domains_in_use;
constexpr dds_domainid_t kMaxLocalDomain = 230;

dds_domainid_t acquire_local_domain(int wire_domain) {
  std::lock_guard<std::mutex> lock(local_domains_mutex);
  if (local_domains_in_use.insert(static_cast<dds_domainid_t>(wire_domain)).second) {
    return static_cast<dds_domainid_t>(wire_domain);
  }
  for (dds_domainid_t id = kMaxLocalDomain;; --id) {
    if (local_domains_in_use.insert(id).second) return id;
    if (id == 0) break;
  }
  throw DdsError("dds_create_domain", DDS_RETCODE_OUT_OF_RESOURCES,
                 "all 231 local domain ids of this process are in use");
}

const dds_topic_descriptor_t* descriptor(TopicKind kind) {
  switch (kind) {
    case TopicKind::kScene:
      return &rhp_dds_SceneState_desc;
    case TopicKind::kDecision:
      return &rhp_dds_PlannerDecision_desc;
    case TopicKind::kTelemetry:
      return &rhp_dds_ArmTelemetry_desc;
    case TopicKind::kCommand:
      return &rhp_dds_Command_desc;
    case TopicKind::kHealth:
      return &rhp_dds_Health_desc;
  }
  return nullptr;
}

class QosGuard {
 public:
  explicit QosGuard(dds_qos_t* qos) : qos_(qos) {}
  QosGuard(const QosGuard&) = delete;
  QosGuard& operator=(const QosGuard&) = delete;
  ~QosGuard() { dds_delete_qos(qos_); }
  [[nodiscard]] dds_qos_t* get() const { return qos_; }

 private:
  dds_qos_t* qos_;
};

}  // namespace

DdsError::DdsError(const std::string& call, dds_return_t code, const std::string& context)
    : std::runtime_error(describe(call, code, context)), code_(code) {}

dds_return_t check_dds(dds_return_t result, const char* call, const std::string& context) {
  if (result < 0) throw DdsError(call, result, context);
  return result;
}

DdsResult DdsResult::from(dds_return_t code, const char* call) {
  if (code >= 0) return {code, {}};
  return {code, describe(call, code, {})};
}

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    if (handle_ > 0) dds_delete(handle_);
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}

Entity::~Entity() {
  // An entity already deleted with its parent returns DDS_RETCODE_BAD_PARAMETER: nothing to do.
  if (handle_ > 0) dds_delete(handle_);
}

const char* topic_name(TopicKind kind) noexcept {
  switch (kind) {
    case TopicKind::kScene:
      return "SceneState";
    case TopicKind::kDecision:
      return "PlannerDecision";
    case TopicKind::kTelemetry:
      return "ArmTelemetry";
    case TopicKind::kCommand:
      return "Command";
    case TopicKind::kHealth:
      return "Health";
  }
  return "?";
}

const std::vector<std::string>& topic_names() {
  static const std::vector<std::string> names = {"SceneState", "PlannerDecision", "ArmTelemetry",
                                                 "Command", "Health"};
  return names;
}

TopicKind topic_from_name(const std::string& name) {
  const auto& names = topic_names();
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<TopicKind>(i);
  }
  std::string allowed;
  for (const auto& n : names) allowed += (allowed.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown topic '" + name + "' (allowed: " + allowed + ")");
}

dds_qos_t* qos_for(TopicKind kind) {
  dds_qos_t* qos = dds_create_qos();
  switch (kind) {
    case TopicKind::kScene:
      // The current scene is state, not an event stream: reliable so a consumer never acts on
      // a stale scene because the newest was lost; TRANSIENT_LOCAL + KEEP_LAST 1 so a late
      // joiner (a restarted operator console) gets the current scene of each cell at once.
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case TopicKind::kDecision:
      // Decisions are a log of what the planner chose, read by consoles and recorders that
      // want every one in order: reliable. VOLATILE: a decision is superseded after one action,
      // a late joiner has no use for the old one. KEEP_LAST 8 (several seconds of decisions)
      // absorbs a reader's hiccup without ever letting a slow reader block the daemon's writer.
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
      break;
    case TopicKind::kTelemetry:
      // High-rate samples each superseded by the next: best effort, no retransmission of
      // samples that are already old; KEEP_LAST 1.
      dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case TopicKind::kCommand:
      // Every command counts: reliable and KEEP_ALL, so none is overwritten before the daemon
      // takes it. VOLATILE: a daemon (re)starting must not act on commands issued before it
      // was there. The writer blocks at most 100 ms on a full history (a daemon that does not
      // take its commands), then the write fails with a timeout that the sender reports.
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
      dds_qset_resource_limits(qos, 64, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
      break;
    case TopicKind::kHealth:
      // The latest state of each component: reliable + TRANSIENT_LOCAL + KEEP_LAST 1 (as the
      // scene). A component publishes at least once a second; the 2 s deadline lets a monitor
      // see a component that went silent (requested_deadline_missed), and automatic liveliness
      // with a 2 s lease marks a dead daemon's instances not-alive even if it never said so.
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_deadline(qos, DDS_SECS(2));
      dds_qset_liveliness(qos, DDS_LIVELINESS_AUTOMATIC, DDS_SECS(2));
      break;
  }
  return qos;
}

LocalDomain::LocalDomain(int wire_domain) : id_(acquire_local_domain(wire_domain)) {}

LocalDomain::~LocalDomain() {
  std::lock_guard<std::mutex> lock(local_domains_mutex);
  local_domains_in_use.erase(id_);
}

Participant::Participant(const DdsSettings& settings)
    : settings_(settings), local_domain_(settings.domain_id) {
  const dds_domainid_t local_id = local_domain_.id();
  const std::string xml = cyclone_xml(settings_);
  domain_ = Entity(check_dds(dds_create_domain(local_id, xml.c_str()), "dds_create_domain",
                             "domain " + std::to_string(settings_.domain_id)));
  participant_ =
      Entity(check_dds(dds_create_participant(local_id, nullptr, nullptr), "dds_create_participant",
                       settings_.security ? "security configuration refused (the "
                                            "reason is on stderr)"
                                          : std::string()));
}

dds_entity_t Participant::topic(TopicKind kind) {
  dds_entity_t& topic = topics_[static_cast<int>(kind)];
  if (topic == 0) {
    QosGuard qos(qos_for(kind));
    topic = check_dds(dds_create_topic(participant_.get(), descriptor(kind), topic_name(kind),
                                       qos.get(), nullptr),
                      "dds_create_topic", topic_name(kind));
  }
  return topic;
}

RawWriter::RawWriter(Participant& participant, TopicKind kind) {
  const dds_entity_t topic = participant.topic(kind);
  QosGuard qos(qos_for(kind));
  writer_ = Entity(check_dds(dds_create_writer(participant.handle(), topic, qos.get(), nullptr),
                             "dds_create_writer", topic_name(kind)));
}

DdsResult RawWriter::write(const void* sample) const {
  return DdsResult::from(dds_write(writer_.get(), sample), "dds_write");
}

std::uint32_t RawWriter::matched_readers() const {
  dds_publication_matched_status_t status{};
  if (dds_get_publication_matched_status(writer_.get(), &status) < 0) return 0;
  return status.current_count;
}

RawReader::RawReader(Participant& participant, TopicKind kind) {
  const dds_entity_t topic = participant.topic(kind);
  QosGuard qos(qos_for(kind));
  reader_ = Entity(check_dds(dds_create_reader(participant.handle(), topic, qos.get(), nullptr),
                             "dds_create_reader", topic_name(kind)));
  waitset_ = Entity(check_dds(dds_create_waitset(participant.handle()), "dds_create_waitset"));
  condition_ = check_dds(dds_create_readcondition(reader_.get(), DDS_ANY_STATE),
                         "dds_create_readcondition", topic_name(kind));
  check_dds(dds_waitset_attach(waitset_.get(), condition_, 0), "dds_waitset_attach");
}

bool RawReader::wait(std::int64_t timeout_ns) const {
  return dds_waitset_wait(waitset_.get(), nullptr, 0, timeout_ns) > 0;
}

std::uint32_t RawReader::matched_writers() const {
  dds_subscription_matched_status_t status{};
  if (dds_get_subscription_matched_status(reader_.get(), &status) < 0) return 0;
  return status.current_count;
}

const char* cell_idl() noexcept {
  return generated::kCellIdl;
}

const char* idl_type_name(TopicKind kind) noexcept {
  switch (kind) {
    case TopicKind::kScene:
      return "rhp_dds::SceneState";
    case TopicKind::kDecision:
      return "rhp_dds::PlannerDecision";
    case TopicKind::kTelemetry:
      return "rhp_dds::ArmTelemetry";
    case TopicKind::kCommand:
      return "rhp_dds::Command";
    case TopicKind::kHealth:
      return "rhp_dds::Health";
  }
  return "";
}

std::string to_cdr(TopicKind kind, const void* sample) {
  dds_ostreamLE_t os;
  constexpr std::uint32_t kXcdr1 = 1;  // CDR_ENC_VERSION_1 of dds/ddsi/q_protocol.h
  dds_ostream_init(&os.x, 0, kXcdr1);
  dds_stream_writeLE(&os, static_cast<const char*>(sample), descriptor(kind)->m_ops);
  // The body is padded to a multiple of 4 bytes, the padding counted in the options' low two
  // bits (XTypes 1.3, 10.6), as Cyclone does on the wire.
  const std::uint32_t body = os.x.m_index;
  const std::uint32_t padding = (4 - body % 4) % 4;
  std::string out;
  out.reserve(4 + body + padding);
  // Encapsulation: identifier CDR_LE (0x0001, big-endian on the wire), then the options.
  out.push_back('\x00');
  out.push_back('\x01');
  out.push_back('\x00');
  out.push_back(static_cast<char>(padding));
  out.append(reinterpret_cast<const char*>(os.x.m_buffer), body);
  out.append(padding, '\0');
  dds_ostream_fini(&os.x);
  return out;
}

}  // namespace rhp::hal::dds
