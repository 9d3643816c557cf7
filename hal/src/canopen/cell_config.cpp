#include "rhp/hal/canopen/cell_config.h"

#include <set>

namespace rhp::hal::canopen {

int CanCellConfig::drive_index(std::uint8_t node_id) const {
  for (std::size_t i = 0; i < drives.size(); ++i) {
    if (drives[i].node_id == node_id) return static_cast<int>(i);
  }
  return -1;
}

int CanCellConfig::min_master_heartbeat_timeout_ms(int sync_us) const {
  // At least 1.5 heartbeat periods, and at least one period plus two SYNC periods (cycle
  // quantisation of the send time plus one late cycle), rounded up to whole ms.
  const int by_ratio = (3 * master_heartbeat_ms + 1) / 2;
  const int by_sync = master_heartbeat_ms + (2 * sync_us + 999) / 1000;
  return by_ratio > by_sync ? by_ratio : by_sync;
}

namespace {

DriveSimConfig read_sim(const config::Reader& r) {
  r.reject_unknown_keys({"min_counts", "max_counts", "max_velocity_cps", "max_accel_cps2", "lag_s",
                         "following_error_counts", "initial_counts", "mode_switch_ms"});
  DriveSimConfig s;
  constexpr int kRange = 2'000'000'000;
  s.min_counts = r.integer("min_counts", s.min_counts, -kRange, kRange);
  s.max_counts = r.integer("max_counts", s.max_counts, -kRange, kRange);
  if (s.min_counts >= s.max_counts)
    throw r.error("max_counts", "must be greater than min_counts (" + std::to_string(s.min_counts) +
                                    "), is " + std::to_string(s.max_counts));
  s.max_velocity_cps = r.number("max_velocity_cps", s.max_velocity_cps, 1.0, 1e9);
  s.max_accel_cps2 = r.number("max_accel_cps2", s.max_accel_cps2, 1.0, 1e11);
  s.lag_s = r.number("lag_s", s.lag_s, 0.0, 1.0);
  s.following_error_counts =
      r.integer("following_error_counts", s.following_error_counts, 1, kRange);
  s.initial_counts = r.integer("initial_counts", (s.min_counts / 2) + (s.max_counts / 2),
                               s.min_counts, s.max_counts);
  s.mode_switch_ms = r.integer("mode_switch_ms", s.mode_switch_ms, 0, 5000);
  return s;
}

}  // namespace

CanCellConfig read_can_config(const config::Reader& root) {
  CanCellConfig c;
  const config::Reader can = root.section("can");
  can.reject_unknown_keys({"interface", "bitrate", "sync_period_us", "heartbeat_producer_ms",
                           "heartbeat_timeout_ms", "pdo_timeout_cycles", "sdo_timeout_ms",
                           "boot_timeout_ms", "mode_switch_timeout_ms", "master_node_id",
                           "master_heartbeat_ms", "master_heartbeat_timeout_ms",
                           "comm_loss_reaction", "quick_stop_option_code"});
  c.interface = can.text("interface", c.interface);
  if (c.interface.empty()) throw can.error("interface", "must not be empty");
  const int bitrate = can.required_integer("bitrate", 10'000, 1'000'000);
  if (bitrate != 125'000 && bitrate != 250'000 && bitrate != 500'000 && bitrate != 1'000'000)
    throw can.error("bitrate", "value " + std::to_string(bitrate) +
                                   " is not one of 125000, 250000, 500000, 1000000");
  c.bitrate = bitrate;
  c.sync_period_us = can.required_integer("sync_period_us", 1000, 100'000);
  c.heartbeat_producer_ms =
      can.integer("heartbeat_producer_ms", c.heartbeat_producer_ms, 1, 10'000);
  c.heartbeat_timeout_ms =
      can.integer("heartbeat_timeout_ms", 3 * c.heartbeat_producer_ms, 1, 30'000);
  if (2 * c.heartbeat_timeout_ms < 3 * c.heartbeat_producer_ms)
    throw can.error("heartbeat_timeout_ms", "value " + std::to_string(c.heartbeat_timeout_ms) +
                                                " must be at least 1.5 x heartbeat_producer_ms (" +
                                                std::to_string(c.heartbeat_producer_ms) +
                                                "), or one late heartbeat faults the arm");
  c.pdo_timeout_cycles = can.integer("pdo_timeout_cycles", c.pdo_timeout_cycles, 2, 1000);
  c.sdo_timeout_ms = can.integer("sdo_timeout_ms", c.sdo_timeout_ms, 5, 10'000);
  c.boot_timeout_ms = can.integer("boot_timeout_ms", c.boot_timeout_ms, 10, 60'000);
  c.mode_switch_timeout_ms =
      can.integer("mode_switch_timeout_ms", c.mode_switch_timeout_ms, 10, 10'000);
  c.master_node_id =
      static_cast<std::uint8_t>(can.integer("master_node_id", c.master_node_id, 1, 127));
  c.master_heartbeat_ms = can.integer("master_heartbeat_ms", c.master_heartbeat_ms, 1, 10'000);
  // 0x1016 holds the time in 16 bits.
  c.master_heartbeat_timeout_ms =
      can.integer("master_heartbeat_timeout_ms", 5 * c.master_heartbeat_ms, 1, 65'535);
  const int min_timeout = c.min_master_heartbeat_timeout_ms(c.sync_period_us);
  if (c.master_heartbeat_timeout_ms < min_timeout)
    throw can.error("master_heartbeat_timeout_ms",
                    "value " + std::to_string(c.master_heartbeat_timeout_ms) +
                        " must be at least " + std::to_string(min_timeout) +
                        " (1.5 x master_heartbeat_ms (" + std::to_string(c.master_heartbeat_ms) +
                        "), and master_heartbeat_ms + 2 x sync_period_us (" +
                        std::to_string(c.sync_period_us) +
                        " us)), or the drives stop on one late heartbeat; allowed [" +
                        std::to_string(min_timeout) + ", 65535]");
  // 0x6007: only reactions that stop the axis under control or latch a fault. "none" (0) would
  // leave an enabled drive holding its last target forever; "disable-voltage" (2) lets it coast.
  const std::string reaction =
      can.choice("comm_loss_reaction", "quick-stop", {"quick-stop", "fault"});
  c.comm_loss_reaction = reaction == "fault" ? 1 : 3;
  // 0x605A: only the codes that decelerate on the quick-stop ramp (0x6085).
  const int qs = can.integer("quick_stop_option_code", c.quick_stop_option_code, 2, 6);
  if (qs != 2 && qs != 6)
    throw can.error("quick_stop_option_code",
                    "value " + std::to_string(qs) +
                        " is not one of 2 (quick-stop ramp, then switch on disabled), 6 "
                        "(quick-stop ramp, stay in quick stop active holding position)");
  c.quick_stop_option_code = static_cast<std::int16_t>(qs);

  const std::vector<config::Reader> drives = root.sequence("drives");
  if (drives.empty()) throw root.error("drives", "required list of drives is missing or empty");
  if (drives.size() > 16)
    throw root.error("drives", "at most 16 drives, found " + std::to_string(drives.size()));
  std::set<int> ids;
  std::set<std::string> names;
  for (const config::Reader& d : drives) {
    d.reject_unknown_keys({"name", "node_id", "sim"});
    DriveConfig drive;
    drive.name = d.text("name", "");
    if (drive.name.empty()) throw d.error("name", "required drive name is missing");
    if (!names.insert(drive.name).second)
      throw d.error("name", "duplicate drive name '" + drive.name + "'");
    const int id = d.required_integer("node_id", 1, 127);
    if (!ids.insert(id).second) throw d.error("node_id", "duplicate node id " + std::to_string(id));
    if (id == c.master_node_id)
      throw d.error("node_id", "value " + std::to_string(id) +
                                   " is the master's own node id (can.master_node_id); allowed "
                                   "[1, 127] except " +
                                   std::to_string(c.master_node_id));
    drive.node_id = static_cast<std::uint8_t>(id);
    drive.sim = read_sim(d.optional_section("sim"));
    c.drives.push_back(drive);
  }
  return c;
}

CanCellConfig load_can_config(const std::string& path) {
  return read_can_config(config::Reader::load_file(path));
}

}  // namespace rhp::hal::canopen
