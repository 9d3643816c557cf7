#include "rhp/hal/canopen/master.h"

#include <cstdio>
#include <iostream>

#include "rhp/hal/can/can_log.h"

namespace rhp::hal::canopen {
namespace {

std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%0*X", digits, v);
  return buf;
}

std::unique_ptr<can::CanBus> maybe_logged(std::unique_ptr<can::CanBus> bus,
                                          can::CanLogger* logger) {
  if (logger == nullptr) return bus;
  return std::make_unique<can::LoggedBus>(std::move(bus), *logger);
}

}  // namespace

const char* to_string(FaultCause cause) {
  switch (cause) {
    case FaultCause::kNone:
      return "none";
    case FaultCause::kHeartbeatTimeout:
      return "heartbeat timeout";
    case FaultCause::kNmtStateLost:
      return "drive not operational (NMT)";
    case FaultCause::kPdoTimeout:
      return "TPDO timeout";
    case FaultCause::kEmcy:
      return "emergency";
    case FaultCause::kDriveFault:
      return "drive fault";
    case FaultCause::kDriveLeftEnabled:
      return "drive left operation enabled";
    case FaultCause::kDriveRebooted:
      return "drive rebooted";
    case FaultCause::kBusOff:
      return "CAN bus-off";
    case FaultCause::kTxFailure:
      return "CAN transmit failure";
  }
  return "unknown";
}

const char* to_string(MasterState state) {
  switch (state) {
    case MasterState::kUnconfigured:
      return "unconfigured";
    case MasterState::kOperational:
      return "operational";
    case MasterState::kFaulted:
      return "faulted";
  }
  return "unknown";
}

std::string describe(const MasterEvent& e, const CanCellConfig& config) {
  std::string who = "bus";
  if (e.drive >= 0 && static_cast<std::size_t>(e.drive) < config.drives.size()) {
    const DriveConfig& d = config.drives[static_cast<std::size_t>(e.drive)];
    who = "drive " + d.name + " (node " + std::to_string(d.node_id) + ")";
  }
  std::string out = "rhp.canopen: cycle " + std::to_string(e.cycle) + ": " + who + ": ";
  switch (e.kind) {
    case MasterEvent::Kind::kFault:
      out += "FAULT: ";
      out += to_string(e.cause);
      if (e.cause == FaultCause::kEmcy)
        out += std::string(" ") + hex(e.code, 4) + " (" +
               emcy_text(static_cast<std::uint16_t>(e.code)) + ")";
      if (e.cause == FaultCause::kDriveFault) out += " statusword " + hex(e.code, 4);
      if (e.cause == FaultCause::kNmtStateLost)
        out += std::string(" (") + to_string(static_cast<NmtState>(e.code)) + ")";
      out += " -> quick stop of all drives";
      break;
    case MasterEvent::Kind::kFaultCleared:
      out += "fault reset accepted; drives to be disabled";
      break;
    case MasterEvent::Kind::kFaultResetRefused:
      out += std::string("fault reset refused: ") + to_string(e.cause) + " persists";
      break;
    case MasterEvent::Kind::kDriveState:
      out += std::string("402 state ") + to_string(e.from) + " -> " + to_string(e.to);
      break;
    case MasterEvent::Kind::kEmcy: {
      const auto code = static_cast<std::uint16_t>(e.code & 0xFFFF);
      const auto reg = static_cast<std::uint8_t>((e.code >> 16) & 0xFF);
      const auto severity = static_cast<EmcySeverity>((e.code >> 24) & 0xFF);
      out += "EMCY " + hex(code, 4) + " (" + emcy_text(code) + "), error register " + hex(reg, 2);
      switch (severity) {
        case EmcySeverity::kReset:
          out += ": error reset";
          break;
        case EmcySeverity::kWarning:
          out += ": warning (error register bits 0-5 clear), not a fault";
          break;
        case EmcySeverity::kError:
          out += ": error";
          break;
      }
      break;
    }
    case MasterEvent::Kind::kErrorFramesSuppressed:
      out += "CAN error frame flood: " + std::to_string(e.code) + " error frames beyond " +
             std::to_string(CanopenMaster::kMaxErrorFramesPerCycle) +
             " per cycle only counted so far";
      break;
    case MasterEvent::Kind::kBusError: {
      can::CanFrame f;
      f.error = true;
      f.id = e.code & 0xFFFF;
      f.data[1] = static_cast<std::uint8_t>(e.code >> 16);
      out += "CAN error frame: " + can::describe(can::decode_error_frame(f));
      break;
    }
    case MasterEvent::Kind::kHeartbeatState:
      out += std::string("heartbeat state ") + to_string(static_cast<NmtState>(e.code));
      break;
    case MasterEvent::Kind::kSupervisionStarted:
      out += "configured; supervision started";
      break;
  }
  return out;
}

CanopenMaster::CanopenMaster(CanCellConfig config, std::unique_ptr<can::CanBus> rt_bus,
                             std::unique_ptr<can::CanBus> service_bus, LogSink sink,
                             const lockfree::Clock& clock)
    : config_(std::move(config)),
      clock_(clock),
      rt_bus_(std::move(rt_bus)),
      service_bus_(std::move(service_bus)),
      sink_(std::move(sink)) {
  if (config_.drives.empty() || config_.drives.size() > kMaxDrives)
    throw CanopenError("CANopen master needs 1.." + std::to_string(kMaxDrives) + " drives");
  if (config_.drive_index(config_.master_node_id) >= 0)
    throw CanopenError("can.master_node_id " + std::to_string(config_.master_node_id) +
                       " is also a drive's node id");
  // The heartbeat goes out from cycle(): with the SYNC period actually used (a caller may run
  // the master at another rate than the file's), one late cycle must not stop the drives.
  const int min_timeout = config_.min_master_heartbeat_timeout_ms(config_.sync_period_us);
  if (config_.master_heartbeat_timeout_ms < min_timeout)
    throw CanopenError(
        "can.master_heartbeat_timeout_ms " + std::to_string(config_.master_heartbeat_timeout_ms) +
        " is too short for master_heartbeat_ms " + std::to_string(config_.master_heartbeat_ms) +
        " at a SYNC period of " + std::to_string(config_.sync_period_us) + " us: at least " +
        std::to_string(min_timeout) + " ms");
  index_of_node_.fill(-1);
  std::vector<can::CanFilter> rt_filters;
  for (std::size_t i = 0; i < config_.drives.size(); ++i) {
    const std::uint8_t n = config_.drives[i].node_id;
    index_of_node_[n] = static_cast<int>(i);
    for (std::uint32_t fn : {kCobTpdo1, kCobTpdo2, kCobHeartbeat, kCobEmcy})
      rt_filters.push_back(can::CanFilter{fn + n, 0x7FF});
  }
  rt_bus_->set_filters(rt_filters);
  service_bus_->set_filters({can::CanFilter{kCobSdoTx, 0x780}});
  sdo_ =
      std::make_unique<SdoClient>(*service_bus_, std::chrono::milliseconds(config_.sdo_timeout_ms));
  worker_ = std::thread([this] { worker_loop(); });
  logger_ = std::thread([this] { logger_loop(); });
}

std::unique_ptr<CanopenMaster> CanopenMaster::open(const CanCellConfig& config,
                                                   can::BusSelection selection,
                                                   can::CanLogger* logger, LogSink sink,
                                                   const lockfree::Clock& clock) {
  auto rt = maybe_logged(can::open_bus(config.interface, selection, sink), logger);
  auto service =
      maybe_logged(can::open_bus(config.interface, selection, [](const std::string&) {}), logger);
  return std::make_unique<CanopenMaster>(config, std::move(rt), std::move(service), std::move(sink),
                                         clock);
}

CanopenMaster::~CanopenMaster() {
  {
    std::lock_guard<std::mutex> lock(jobs_mutex_);
    stop_ = true;
  }
  jobs_cv_.notify_all();
  worker_.join();
  logger_.join();
}

void CanopenMaster::log(const std::string& line) {
  std::lock_guard<std::mutex> lock(sink_mutex_);
  if (sink_) {
    sink_(line);
  } else {
    std::cerr << line << "\n";
  }
}

// ---------------------------------------------------------------- worker thread

void CanopenMaster::post(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(jobs_mutex_);
    jobs_.push_back(std::move(job));
  }
  jobs_cv_.notify_all();
}

void CanopenMaster::worker_loop() {
  for (;;) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(jobs_mutex_);
      jobs_cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      if (stop_) return;  // pending jobs' futures report broken_promise
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    job();
  }
}

void CanopenMaster::logger_loop() {
  for (;;) {
    bool stopping = false;
    {
      std::unique_lock<std::mutex> lock(jobs_mutex_);
      jobs_cv_.wait_for(lock, std::chrono::milliseconds(10), [&] { return stop_; });
      stopping = stop_;
    }
    MasterEvent event;
    while (events_.try_pop(event)) log(describe(event, config_));
    if (stopping) return;
  }
}

std::future<void> CanopenMaster::configure_async() {
  auto task = std::make_shared<std::packaged_task<void()>>([this] { configure_all(); });
  std::future<void> result = task->get_future();
  post([task] { (*task)(); });
  return result;
}

void CanopenMaster::configure() {
  configure_async().get();
}

std::future<SdoResult> CanopenMaster::sdo_upload(std::uint8_t node, std::uint16_t index,
                                                 std::uint8_t sub) {
  auto task = std::make_shared<std::packaged_task<SdoResult()>>(
      [=] { return sdo_->upload(node, index, sub); });
  std::future<SdoResult> result = task->get_future();
  post([task] { (*task)(); });
  return result;
}

std::future<SdoResult> CanopenMaster::sdo_download(std::uint8_t node, std::uint16_t index,
                                                   std::uint8_t sub, std::uint32_t value,
                                                   std::uint8_t size) {
  auto task = std::make_shared<std::packaged_task<SdoResult()>>(
      [=] { return sdo_->download(node, index, sub, value, size); });
  std::future<SdoResult> result = task->get_future();
  post([task] { (*task)(); });
  return result;
}

void CanopenMaster::sdo_write(const DriveConfig& d, std::uint16_t index, std::uint8_t sub,
                              std::uint32_t value, std::uint8_t size, const char* step) {
  const SdoResult r = sdo_->download(d.node_id, index, sub, value, size);
  if (!r.ok) throw CanopenError("configuring drive " + d.name + ": " + step + ": " + r.error);
}

std::uint32_t CanopenMaster::sdo_read(const DriveConfig& d, std::uint16_t index, std::uint8_t sub,
                                      const char* step) {
  const SdoResult r = sdo_->upload(d.node_id, index, sub);
  if (!r.ok) throw CanopenError("configuring drive " + d.name + ": " + step + ": " + r.error);
  return r.value;
}

void CanopenMaster::configure_all() {
  const auto start = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < config_.drives.size(); ++i) configure_drive(i);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::steady_clock::now() - start);
  log("rhp.canopen: " + std::to_string(config_.drives.size()) +
      " drives configured and started on " + rt_bus_->name() + " in " + std::to_string(ms.count()) +
      " ms");
}

void CanopenMaster::map_pdo(const DriveConfig& d, const char* name, std::uint16_t comm_index,
                            std::uint16_t map_index, std::uint32_t cob_id,
                            std::initializer_list<std::pair<std::uint32_t, const char*>> entries) {
  const std::string pdo(name);
  sdo_write(d, comm_index, 1, kPdoInvalid | cob_id, 4, ("disabling " + pdo).c_str());
  sdo_write(d, map_index, 0, 0, 1, ("clearing " + pdo + " mapping").c_str());
  std::uint8_t sub = 0;
  for (const auto& [entry, what] : entries)
    sdo_write(d, map_index, ++sub, entry, 4,
              ("mapping " + std::string(what) + " to " + pdo).c_str());
  sdo_write(d, map_index, 0, sub, 1, ("setting " + pdo + " mapping count").c_str());
  sdo_write(d, comm_index, 2, 1, 1, (pdo + " transmission type synchronous (every SYNC)").c_str());
  sdo_write(d, comm_index, 1, cob_id, 4, ("enabling " + pdo).c_str());
}

void CanopenMaster::disable_pdos(const DriveConfig& d, const char* kind, std::uint16_t first,
                                 std::uint16_t last) {
  for (std::uint32_t comm = first; comm <= last; ++comm) {
    const auto index = static_cast<std::uint16_t>(comm);
    const SdoResult r = sdo_->upload(d.node_id, index, 1);
    if (!r.ok && (r.abort_code == kAbortNoObject || r.abort_code == kAbortNoSubindex))
      continue;  // the drive has no such PDO: nothing to disable
    const std::string step = std::string("disabling unused ") + kind + " " + hex(index, 4) + ":01";
    if (!r.ok) throw CanopenError("configuring drive " + d.name + ": " + step + ": " + r.error);
    if ((r.value & kPdoInvalid) != 0) continue;  // already not valid
    // Only bit 31 changes: the CAN-ID of a valid PDO must not be changed in the same write.
    sdo_write(d, index, 1, r.value | kPdoInvalid, 4, step.c_str());
  }
}

void CanopenMaster::set_mode(const DriveConfig& d, std::uint8_t mode) {
  sdo_write(d, 0x6060, 0, mode, 1, "mode of operation 0x6060 = 8 (CSP)");
  // A drive may take a while to switch (CiA 402: 0x6061 shows the mode once it is active).
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + std::chrono::milliseconds(config_.mode_switch_timeout_ms);
  for (;;) {
    const std::uint32_t shown =
        sdo_read(d, 0x6061, 0, "reading mode of operation display 0x6061") & 0xFF;
    if (shown == mode) return;
    if (std::chrono::steady_clock::now() >= deadline)
      throw CanopenError(
          "configuring drive " + d.name + ": mode of operation display 0x6061 is " +
          std::to_string(shown) + " after " + std::to_string(config_.mode_switch_timeout_ms) +
          " ms (can.mode_switch_timeout_ms), expected " + std::to_string(mode) + " (CSP)");
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

void CanopenMaster::configure_drive(std::size_t i) {
  const DriveConfig& d = config_.drives[i];
  const std::uint8_t n = d.node_id;
  epoch_[i].store(0, std::memory_order_seq_cst);  // RT stops supervising before the reset

  // NMT reset communication, then wait for the boot-up heartbeat.
  service_bus_->set_filters(
      {can::CanFilter{kCobSdoTx, 0x780}, can::CanFilter{kCobHeartbeat + n, 0x7FF}});
  can::CanFrame frame;
  while (service_bus_->receive(frame)) {
  }
  resets_requested_[i].fetch_add(1, std::memory_order_acq_rel);
  if (service_bus_->send(encode_nmt(NmtCommand::kResetCommunication, n)) != can::SendStatus::kOk) {
    resets_requested_[i].fetch_sub(1, std::memory_order_acq_rel);
    throw CanopenError("configuring drive " + d.name +
                       ": NMT reset communication could not be sent");
  }
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(config_.boot_timeout_ms);
  bool booted = false;
  while (!booted && std::chrono::steady_clock::now() < deadline) {
    if (!service_bus_->wait_readable(20)) continue;
    while (service_bus_->receive(frame)) {
      const auto hb = decode_heartbeat(frame);
      if (hb && hb->node == n && hb->state == NmtState::kBootUp) booted = true;
    }
  }
  service_bus_->set_filters({can::CanFilter{kCobSdoTx, 0x780}});
  if (!booted) {
    resets_requested_[i].fetch_sub(1, std::memory_order_acq_rel);  // no boot-up to explain
    throw CanopenError("configuring drive " + d.name + " (node " + std::to_string(n) +
                       "): no boot-up heartbeat within " + std::to_string(config_.boot_timeout_ms) +
                       " ms after NMT reset communication");
  }

  const std::uint32_t device_type = sdo_read(d, 0x1000, 0, "reading device type 0x1000");
  if ((device_type & 0xFFFF) != 402)
    throw CanopenError("configuring drive " + d.name + ": device type " + hex(device_type, 8) +
                       " is not a CiA 402 drive (profile 402 = 0x0192 in the low 16 bits)");
  // PDOs this project does not use must not put frames on the bus or act on stray ones.
  disable_pdos(d, "RPDO", 0x1401, 0x1403);
  disable_pdos(d, "TPDO", 0x1802, 0x1803);
  // RPDO1: controlword + target position, acted on at the next SYNC.
  map_pdo(d, "RPDO1", 0x1400, 0x1600, kCobRpdo1 + n,
          {{kMapControlword, "controlword"}, {kMapTargetPosition, "target position"}});
  // TPDO1: statusword + position actual; TPDO2: velocity actual; both on every SYNC.
  map_pdo(d, "TPDO1", 0x1800, 0x1A00, kCobTpdo1 + n,
          {{kMapStatusword, "statusword"}, {kMapPositionActual, "position actual"}});
  map_pdo(d, "TPDO2", 0x1801, 0x1A01, kCobTpdo2 + n, {{kMapVelocityActual, "velocity actual"}});
  // Heartbeat producer, SYNC period, cyclic synchronous position mode.
  sdo_write(d, 0x1017, 0, static_cast<std::uint32_t>(config_.heartbeat_producer_ms), 2,
            "heartbeat producer time 0x1017");
  sdo_write(d, 0x1006, 0, static_cast<std::uint32_t>(config_.sync_period_us), 4,
            "SYNC period 0x1006");
  // Reactions before the supervision that triggers them: communication loss -> 0x6007, and
  // what quick stop means on this drive -> 0x605A (not the drive's default).
  sdo_write(d, 0x6007, 0, static_cast<std::uint16_t>(config_.comm_loss_reaction), 2,
            config_.comm_loss_reaction == abort_connection_option::kQuickStop
                ? "abort connection option 0x6007 = 3 (quick stop)"
                : "abort connection option 0x6007 = 1 (fault)");
  sdo_write(d, 0x605A, 0, static_cast<std::uint16_t>(config_.quick_stop_option_code), 2,
            config_.quick_stop_option_code == quick_stop_option::kRampAndHold
                ? "quick stop option 0x605A = 6 (quick-stop ramp, stay in quick stop active)"
                : "quick stop option 0x605A = 2 (quick-stop ramp, then switch on disabled)");
  // The drive supervises the master: consumer heartbeat entry 1 on the master's node id.
  const std::uint32_t consumers =
      sdo_read(d, 0x1016, 0, "reading consumer heartbeat entries 0x1016:00") & 0xFF;
  if (consumers < 1)
    throw CanopenError("configuring drive " + d.name +
                       ": 0x1016:00 reports no consumer heartbeat entry; the drive could not "
                       "supervise the master");
  sdo_write(
      d, 0x1016, 1,
      encode_consumer_heartbeat(config_.master_node_id,
                                static_cast<std::uint16_t>(config_.master_heartbeat_timeout_ms)),
      4, "consumer heartbeat 0x1016:01 (master node id, master_heartbeat_timeout_ms)");
  set_mode(d, 8);
  // Where the drive is, so that the first RPDO holds it there (never target 0).
  const auto sw = static_cast<std::uint16_t>(sdo_read(d, 0x6041, 0, "reading statusword 0x6041"));
  const auto pos =
      static_cast<std::int32_t>(sdo_read(d, 0x6064, 0, "reading position actual 0x6064"));
  initial_statusword_[i].store(sw, std::memory_order_relaxed);
  initial_position_[i].store(pos, std::memory_order_relaxed);

  if (service_bus_->send(encode_nmt(NmtCommand::kStart, n)) != can::SendStatus::kOk)
    throw CanopenError("configuring drive " + d.name + ": NMT start could not be sent");
  epoch_[i].store(next_epoch_++, std::memory_order_release);
}

// ---------------------------------------------------------------- RT thread

void CanopenMaster::emit(MasterEvent event) noexcept {
  event.cycle = cycle_;
  (void)events_.try_push(event);  // a full queue drops the event; events_dropped() counts it
}

void CanopenMaster::raise_fault(FaultCause cause, int drive, std::uint32_t code) noexcept {
  if (state_ == MasterState::kFaulted) return;  // first cause wins; later ones follow from it
  state_ = MasterState::kFaulted;
  fault_ = FaultInfo{cause, drive, code, cycle_};
  faulted_shared_.store(true, std::memory_order_release);
  MasterEvent e;
  e.kind = MasterEvent::Kind::kFault;
  e.drive = static_cast<std::int8_t>(drive);
  e.cause = cause;
  e.code = code;
  emit(e);
}

void CanopenMaster::set_target(std::size_t drive, std::int32_t counts) noexcept {
  if (drive >= config_.drives.size()) return;
  rt_[drive].target = counts;
  rt_[drive].target_set = true;
}

void CanopenMaster::command(DriveGoal goal) noexcept {
  goal_ = goal;
}
void CanopenMaster::request_fault_reset() noexcept {
  reset_requested_ = true;
}

bool CanopenMaster::all_in(Cia402State state) const noexcept {
  for (std::size_t i = 0; i < config_.drives.size(); ++i) {
    if (!status_[i].supervised || status_[i].state != state) return false;
  }
  return true;
}

void CanopenMaster::handle_frame(const can::CanFrame& f, std::int64_t now_ns) noexcept {
  if (f.error) {
    handle_error_frame(f, true);
    return;
  }
  if (f.extended || f.rtr) return;
  const std::uint8_t node = node_of(f.id);
  const int idx = index_of_node_[node];
  if (idx < 0) return;
  const auto i = static_cast<std::size_t>(idx);
  DriveStatus& s = status_[i];
  switch (function_of(f.id)) {
    case kCobTpdo1:
      if (const auto fb = decode_tpdo1(f)) {
        s.statusword = fb->statusword;
        s.position_counts = fb->position_counts;
        s.state = decode_statusword(fb->statusword);
        s.last_tpdo_ns = now_ns;
        ++s.tpdo_count;
      }
      break;
    case kCobTpdo2:
      if (const auto v = decode_tpdo2(f)) s.velocity_cps = *v;
      break;
    case kCobHeartbeat:
      if (const auto hb = decode_heartbeat(f)) {
        s.last_heartbeat_ns = now_ns;
        if (hb->state != s.nmt) {
          MasterEvent e;
          e.kind = MasterEvent::Kind::kHeartbeatState;
          e.drive = static_cast<std::int8_t>(idx);
          e.code = static_cast<std::uint32_t>(hb->state);
          emit(e);
        }
        s.nmt = hb->state;
        if (hb->state == NmtState::kOperational) rt_[i].seen_operational = true;
        // A boot-up from a supervised drive that has been operational since supervision started,
        // and that none of our NMT resets explains, is a reboot. Both conditions matter: a stale
        // pre-reset "operational" heartbeat may still be queued ahead of our reset's boot-up, and
        // a power-on boot-up may be counted against our reset ahead of the reset's own boot-up.
        bool explained = false;
        if (hb->state == NmtState::kBootUp &&
            rt_[i].bootups_explained < resets_requested_[i].load(std::memory_order_acquire)) {
          ++rt_[i].bootups_explained;
          explained = true;
        }
        if (hb->state == NmtState::kBootUp && !explained && s.supervised &&
            rt_[i].seen_operational && epoch_[i].load(std::memory_order_acquire) != 0) {
          s.supervised = false;
          rt_[i].rebooted = true;
          raise_fault(FaultCause::kDriveRebooted, idx, 0);
        }
      }
      break;
    case kCobEmcy:
      if (const auto em = decode_emcy(f)) {
        const EmcySeverity severity = classify_emcy(em->error_code, em->error_register);
        s.last_emcy_code = em->error_code;
        s.last_emcy_register = em->error_register;
        if (severity == EmcySeverity::kWarning) ++s.emcy_warnings;
        MasterEvent e;
        e.kind = MasterEvent::Kind::kEmcy;
        e.drive = static_cast<std::int8_t>(idx);
        e.code = em->error_code | (static_cast<std::uint32_t>(em->error_register) << 16) |
                 (static_cast<std::uint32_t>(severity) << 24);
        emit(e);
        if (severity == EmcySeverity::kError && s.supervised)
          raise_fault(FaultCause::kEmcy, idx, em->error_code);
      }
      break;
    default:
      break;
  }
}

void CanopenMaster::handle_error_frame(const can::CanFrame& f, bool full) noexcept {
  const can::CanErrorInfo info = can::decode_error_frame(f);
  if (info.bus_off) {
    bus_off_ = true;
    raise_fault(FaultCause::kBusOff, -1, f.id);
  } else if (info.restarted || info.error_active) {
    bus_off_ = false;  // a state change: the controller is error active again
  }
  if (!full) return;
  if (info.bus_off != last_bus_error_.bus_off ||
      info.error_passive != last_bus_error_.error_passive || info.rx_overflow || info.tx_overflow ||
      info.restarted || info.error_active) {
    MasterEvent e;
    e.kind = MasterEvent::Kind::kBusError;
    e.code = (f.id & 0xFFFF) | (static_cast<std::uint32_t>(f.data[1]) << 16);
    emit(e);
  }
  last_bus_error_ = info;
}

void CanopenMaster::try_fault_reset(std::int64_t now_ns) noexcept {
  const std::int64_t hb_timeout_ns = std::int64_t{config_.heartbeat_timeout_ms} * 1'000'000;
  const std::int64_t pdo_timeout_ns = config_.pdo_timeout_cycles * config_.sync_period_ns();
  FaultCause persisting = FaultCause::kNone;
  int who = -1;
  if (bus_off_) persisting = FaultCause::kBusOff;
  for (std::size_t i = 0; i < config_.drives.size() && persisting == FaultCause::kNone; ++i) {
    const DriveStatus& s = status_[i];
    who = static_cast<int>(i);
    if (!s.supervised) {
      persisting = rt_[i].rebooted ? FaultCause::kDriveRebooted : FaultCause::kNone;
      continue;
    }
    if (now_ns - s.last_heartbeat_ns > hb_timeout_ns)
      persisting = FaultCause::kHeartbeatTimeout;
    else if (s.nmt != NmtState::kOperational)
      persisting = FaultCause::kNmtStateLost;
    else if (now_ns - s.last_tpdo_ns > pdo_timeout_ns)
      persisting = FaultCause::kPdoTimeout;
  }
  if (persisting != FaultCause::kNone) {
    MasterEvent e;
    e.kind = MasterEvent::Kind::kFaultResetRefused;
    e.drive = static_cast<std::int8_t>(persisting == FaultCause::kBusOff ? -1 : who);
    e.cause = persisting;
    emit(e);
    return;
  }
  bool all_supervised = true;
  for (std::size_t i = 0; i < config_.drives.size(); ++i) {
    all_supervised = all_supervised && status_[i].supervised;
    rt_[i].target_set = false;
    if (status_[i].state == Cia402State::kFault ||
        status_[i].state == Cia402State::kFaultReactionActive) {
      rt_[i].reset_pulse = true;
      rt_[i].reset_cycles = 0;
    }
  }
  state_ = all_supervised ? MasterState::kOperational : MasterState::kUnconfigured;
  fault_ = FaultInfo{};
  goal_ = DriveGoal::kDisabled;
  consecutive_tx_errors_ = 0;
  faulted_shared_.store(false, std::memory_order_release);
  MasterEvent e;
  e.kind = MasterEvent::Kind::kFaultCleared;
  emit(e);
}

CycleResult CanopenMaster::cycle() noexcept {
  const std::int64_t now_ns = clock_.now_ns();
  ++cycle_;
  CycleResult result;
  const std::size_t count = config_.drives.size();

  // 1. Supervision starts when the worker finished configuring a drive.
  bool all_supervised = true;
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint32_t epoch = epoch_[i].load(std::memory_order_acquire);
    DriveStatus& s = status_[i];
    if (epoch == 0) {
      s.supervised = false;
    } else if (epoch != rt_[i].seen_epoch) {
      rt_[i].seen_epoch = epoch;
      rt_[i].rebooted = false;
      rt_[i].seen_operational = false;
      rt_[i].target_set = false;
      rt_[i].supervision_start_ns = now_ns;
      rt_[i].first_rpdo = true;
      // Start from what the configuration read by SDO, not from "nothing received" zeros.
      s.statusword = initial_statusword_[i].load(std::memory_order_relaxed);
      s.state = decode_statusword(s.statusword);
      s.position_counts = initial_position_[i].load(std::memory_order_relaxed);
      s.velocity_cps = 0;
      s.supervised = true;
      s.last_heartbeat_ns = now_ns;
      s.last_tpdo_ns = now_ns;
      MasterEvent e;
      e.kind = MasterEvent::Kind::kSupervisionStarted;
      e.drive = static_cast<std::int8_t>(i);
      emit(e);
    }
    all_supervised = all_supervised && s.supervised;
  }
  if (state_ == MasterState::kUnconfigured && all_supervised) state_ = MasterState::kOperational;

  // 2. Everything that arrived since the last cycle.
  can::CanFrame frame;
  while (result.frames_received < kMaxFramesPerCycle && rt_bus_->receive(frame)) {
    ++result.frames_received;
    if (frame.error && ++result.error_frames > kMaxErrorFramesPerCycle) {
      ++result.error_frames_suppressed;
      handle_error_frame(frame, false);  // bus state only: a bus-off is never lost
      continue;
    }
    handle_frame(frame, now_ns);
  }
  if (result.error_frames_suppressed > 0) {
    error_frames_suppressed_ += static_cast<std::uint64_t>(result.error_frames_suppressed);
    // One line per second of flood at most (250 cycles at the default rate).
    if (suppressed_reported_cycle_ == 0 || cycle_ - suppressed_reported_cycle_ >= 250) {
      suppressed_reported_cycle_ = cycle_;
      MasterEvent e;
      e.kind = MasterEvent::Kind::kErrorFramesSuppressed;
      e.code = static_cast<std::uint32_t>(error_frames_suppressed_);
      emit(e);
    }
  }

  // 3. Timeouts and drive states.
  const std::int64_t hb_timeout_ns = std::int64_t{config_.heartbeat_timeout_ms} * 1'000'000;
  const std::int64_t pdo_timeout_ns = config_.pdo_timeout_cycles * config_.sync_period_ns();
  for (std::size_t i = 0; i < count; ++i) {
    DriveStatus& s = status_[i];
    if (!s.supervised) continue;
    const int idx = static_cast<int>(i);
    if (now_ns - s.last_heartbeat_ns > hb_timeout_ns)
      raise_fault(FaultCause::kHeartbeatTimeout, idx, 0);
    if (s.nmt != NmtState::kOperational && now_ns - rt_[i].supervision_start_ns > hb_timeout_ns)
      raise_fault(FaultCause::kNmtStateLost, idx, static_cast<std::uint32_t>(s.nmt));
    if (now_ns - s.last_tpdo_ns > pdo_timeout_ns) raise_fault(FaultCause::kPdoTimeout, idx, 0);
    if (s.state == Cia402State::kFault || s.state == Cia402State::kFaultReactionActive) {
      if (!rt_[i].reset_pulse) raise_fault(FaultCause::kDriveFault, idx, s.statusword);
    }
    // Uninvited only: not after our own quick stop (the first RPDO after configuration).
    if (rt_[i].reported_state == Cia402State::kOperationEnabled &&
        s.state != Cia402State::kOperationEnabled && goal_ == DriveGoal::kEnabled &&
        state_ != MasterState::kFaulted && s.controlword != controlword::kQuickStop)
      raise_fault(FaultCause::kDriveLeftEnabled, idx, s.statusword);
    if (s.state != rt_[i].reported_state) {
      MasterEvent e;
      e.kind = MasterEvent::Kind::kDriveState;
      e.drive = static_cast<std::int8_t>(i);
      e.from = rt_[i].reported_state;
      e.to = s.state;
      emit(e);
      rt_[i].reported_state = s.state;
    }
  }

  // 4. Fault reset, if asked.
  if (reset_requested_) {
    reset_requested_ = false;
    if (state_ == MasterState::kFaulted) try_fault_reset(now_ns);
  }

  // 5. RPDOs, then SYNC.
  const bool faulted = state_ == MasterState::kFaulted;
  bool tx_error = false;
  for (std::size_t i = 0; i < count; ++i) {
    DriveStatus& s = status_[i];
    if (!s.supervised) continue;
    DriveRt& r = rt_[i];
    if (r.reset_pulse && (s.state != Cia402State::kFault || ++r.reset_cycles > 200))
      r.reset_pulse = false;
    const DriveGoal goal = faulted ? DriveGoal::kQuickStop : goal_;
    std::uint16_t cw = next_controlword(s.state, goal, r.reset_pulse, s.controlword);
    if (r.first_rpdo) {
      cw = controlword::kQuickStop;  // never enables; stops and holds an enabled drive
      r.first_rpdo = false;
    }
    const bool track = !faulted && goal == DriveGoal::kEnabled &&
                       s.state == Cia402State::kOperationEnabled && r.target_set;
    if (s.state != Cia402State::kOperationEnabled) r.target_set = false;
    const std::int32_t target = track ? r.target : s.position_counts;
    const can::SendStatus st =
        rt_bus_->send(encode_rpdo1(config_.drives[i].node_id, RpdoCommand{cw, target}));
    s.controlword = cw;
    s.target_counts = target;
    if (st == can::SendStatus::kOk) ++result.frames_sent;
    if (st == can::SendStatus::kDropped) ++result.tx_dropped;
    if (st == can::SendStatus::kError) tx_error = true;
  }
  const can::SendStatus st = rt_bus_->send(encode_sync());
  if (st == can::SendStatus::kOk) ++result.frames_sent;
  if (st == can::SendStatus::kDropped) ++result.tx_dropped;
  if (st == can::SendStatus::kError) tx_error = true;
  // 6. The master's own heartbeat, supervised by every drive (0x1016).
  if (heartbeat_on_ && now_ns >= next_heartbeat_ns_) {
    const std::int64_t period = std::int64_t{config_.master_heartbeat_ms} * 1'000'000;
    const can::SendStatus hb =
        rt_bus_->send(encode_heartbeat(config_.master_node_id, NmtState::kOperational));
    if (hb == can::SendStatus::kOk) {
      ++result.frames_sent;
      result.heartbeat_sent = true;
    }
    if (hb == can::SendStatus::kDropped) ++result.tx_dropped;
    if (hb == can::SendStatus::kError) tx_error = true;
    next_heartbeat_ns_ = (next_heartbeat_ns_ == 0 || now_ns - next_heartbeat_ns_ > period)
                             ? now_ns + period
                             : next_heartbeat_ns_ + period;
  }
  consecutive_tx_errors_ = tx_error ? consecutive_tx_errors_ + 1 : 0;
  if (consecutive_tx_errors_ >= 3) raise_fault(FaultCause::kTxFailure, -1, 0);

  result.faulted = state_ == MasterState::kFaulted;
  return result;
}

}  // namespace rhp::hal::canopen
