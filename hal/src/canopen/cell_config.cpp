#include "rhp/hal/canopen/cell_config.h"

#include <set>

namespace rhp::hal::canopen {

int CanCellConfig::drive_index(std::uint8_t node_id) const {
  for (std::size_t i = 0; i < drives.size(); ++i) {
    if (drives[i].node_id == node_id) return static_cast<int>(i);
  }
  return -1;
}

namespace {

DriveSimConfig read_sim(const config::Reader& r) {
  r.reject_unknown_keys({"min_counts", "max_counts", "max_velocity_cps", "max_accel_cps2", "lag_s",
                         "following_error_counts", "initial_counts"});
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
  return s;
}

}  // namespace

CanCellConfig read_can_config(const config::Reader& root) {
  CanCellConfig c;
  const config::Reader can = root.section("can");
  can.reject_unknown_keys({"interface", "bitrate", "sync_period_us", "heartbeat_producer_ms",
                           "heartbeat_timeout_ms", "pdo_timeout_cycles", "sdo_timeout_ms",
                           "boot_timeout_ms"});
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
