// `rhp can-log`: CAN logs in the can-utils format (candump -l / -L [-x], canplayer).
//
//   rhp can-log check FILE [--json]   frames per interface and kind, first/last stamp, whether
//                                     stamps go backwards; exit 0 if every line parses, 1 if a
//                                     line is malformed (named with its line number), 2 usage
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "rhp/app/command.h"
#include "rhp/hal/can/can_log_record.h"

namespace {

using namespace rhp::hal::can;

struct CanLogOptions {
  std::string file;
  bool json = false;
};

nlohmann::json summary_json(const CanLogSummary& summary) {
  nlohmann::json interfaces = nlohmann::json::object();
  for (const auto& [iface, counts] : summary.interfaces) {
    nlohmann::json j;
    j["frames"] = counts.total();
    for (std::size_t k = 0; k < kCanLogFrameClassCount; ++k) {
      j[to_string(static_cast<CanLogFrameClass>(k))] = counts.frames[k];
    }
    j["received"] = counts.received;
    j["transmitted"] = counts.transmitted;
    j["socket_dropped"] = counts.dropped;
    interfaces[iface] = j;
  }
  nlohmann::json j;
  j["file"] = summary.path;
  j["ok"] = summary.ok();
  j["error"] = summary.ok() ? nlohmann::json(nullptr) : nlohmann::json(summary.error);
  j["lines"] = summary.lines;
  j["frames"] = summary.frames;
  j["drop_notes"] = summary.drop_notes;
  j["interfaces"] = interfaces;
  // Stamps in ns as written in the log (candump -l: wall clock); null for a log without frames.
  j["first_stamp_ns"] =
      summary.frames > 0 ? nlohmann::json(summary.first_stamp_ns) : nlohmann::json(nullptr);
  j["last_stamp_ns"] =
      summary.frames > 0 ? nlohmann::json(summary.last_stamp_ns) : nlohmann::json(nullptr);
  j["backward_steps"] = summary.backward_steps;
  j["largest_backward_step_ns"] = summary.largest_backward_step_ns;
  j["first_backward_line"] =
      summary.backward_steps > 0 ? nlohmann::json(summary.first_backward_line) : nullptr;
  j["torn_tail"] = summary.torn_tail;
  j["torn_tail_bytes"] = summary.torn_tail_bytes;
  return j;
}

int run_check(const CanLogOptions& o) {
  const CanLogSummary summary = check_log_file(o.file);
  if (o.json) {
    std::cout << summary_json(summary).dump(2) << "\n";
  } else {
    std::cout << format_summary(summary);
  }
  if (!summary.ok()) std::cerr << "rhp.can-log: error: " << summary.error << "\n";
  return summary.ok() ? 0 : 1;
}

void setup_can_log(CLI::App& sub) {
  auto o = std::make_shared<CanLogOptions>();
  sub.require_subcommand(1);
  CLI::App* check = sub.add_subcommand(
      "check", "Summarise a can-utils CAN log (candump -l/-L [-x]); exit 1 on a malformed line");
  check->add_option("file", o->file, "the log file")->required();
  check->add_flag("--json", o->json, "print the summary as JSON");
  check->callback([o] {
    try {
      rhp::app::set_exit_code(run_check(*o));
    } catch (const std::exception& e) {
      std::cerr << "rhp.can-log: error: " << e.what() << "\n";
      rhp::app::set_exit_code(1);
    }
  });
}

const bool kRegistered = rhp::app::register_command(
    {"can-log", "Check a CAN log in the can-utils format", &setup_can_log});

}  // namespace
