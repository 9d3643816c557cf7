// `rhp cell start|stop|pause|resume` and `rhp status`: a person's commands to a running rhpd over
// its command socket (rhp/app/control_socket.h).
//
//   rhp cell start --target 0 --region 0.1 -0.12 [--radius 0.05] [--socket PATH]
//   rhp cell stop
//   rhp status [--json]
#include <iomanip>
#include <iostream>

#include "rhp/app/command.h"
#include "rhp/app/control_socket.h"
#include "rhp/app/daemon_config.h"

namespace {

struct CellArgs {
  std::string socket = rhp::app::DaemonConfig{}.socket_path;
  int target = 0;
  std::vector<double> region;
  double radius = 0.0;
  bool json = false;
  int timeout_ms = 5000;
};

int send(const CellArgs& args, const nlohmann::json& request) {
  try {
    const nlohmann::json reply = rhp::app::control_request(args.socket, request, args.timeout_ms);
    if (!reply.value("ok", false)) {
      std::cerr << "rhp: rhpd refused '" << request.value("command", "")
                << "': " << reply.value("error", std::string("no reason given")) << "\n";
      return 1;
    }
    if (args.json || request.value("command", "") != "status") {
      std::cout << reply.dump(args.json ? 2 : -1) << "\n";
      return 0;
    }
    const auto& arm = reply["arm"];
    const auto& tasks = reply["tasks"];
    const auto& planner = reply["planner"];
    std::cout << "state: " << reply.value("state", "?")
              << (reply.value("paused", false) ? " (paused)" : "") << "  pid "
              << reply.value("pid", 0L) << "  ready after " << reply.value("ready_ms", -1.0)
              << " ms\n";
    if (!reply.value("error", std::string()).empty())
      std::cout << "error: " << reply["error"].get<std::string>() << "\n";
    std::cout << "arm: master " << arm.value("master", "?")
              << (arm.value("all_enabled", false) ? ", enabled" : ", not enabled")
              << (arm.value("fault", std::string()).empty()
                      ? std::string()
                      : ", fault " + arm["fault"].get<std::string>())
              << ", cycle " << arm.value("cycle", 0UL) << "\n";
    std::cout << "tasks: " << tasks.value("started", 0) << " started, "
              << tasks.value("succeeded", 0) << " succeeded, " << tasks.value("dropped", 0)
              << " dropped, " << tasks.value("timed_out", 0) << " timed out, "
              << tasks.value("aborted", 0) << " aborted\n";
    if (!tasks["current"].is_null())
      std::cout << "current task: " << tasks["current"].dump() << "\n";
    std::cout << "planner: " << planner.value("decisions", 0UL) << " decisions, "
              << planner.value("misses", 0UL) << " misses, " << planner.value("late_decisions", 0UL)
              << " late, " << planner.value("fallbacks", 0UL) << " fallbacks, "
              << planner.value("rerooted", 0UL) << " re-rooted, mean " << std::fixed
              << std::setprecision(1) << planner.value("mean_decision_ms", 0.0) << " ms (lead "
              << planner.value("lead_ms", 0.0) << " ms)\n";
    std::cout << "motion: idle " << std::setprecision(3)
              << reply["motion"].value("idle_fraction", 0.0) << " of the time moving\n";
    std::cout << "memory: resident " << reply["process"].value("rss_kib", -1L) << " KiB, locked "
              << reply["process"].value("locked_kib", -1L) << " KiB\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "rhp: " << e.what() << "\n";
    return 1;
  }
}

void add_common(CLI::App& sub, CellArgs& args) {
  sub.add_option("--socket", args.socket, "rhpd's command socket (daemon.socket)");
  sub.add_option("--timeout-ms", args.timeout_ms, "reply timeout")->check(CLI::Range(1, 600000));
}

void setup_cell(CLI::App& sub) {
  auto args = std::make_shared<CellArgs>();
  sub.require_subcommand(1);
  CLI::App* start = sub.add_subcommand("start", "start a task: move the target to a region");
  add_common(*start, *args);
  start->add_option("--target", args->target, "target object identity");
  start->add_option("--region", args->region, "region centre X Y (m, cell frame)")->expected(2);
  start->add_option("--radius", args->radius, "region radius (m)")->check(CLI::Range(0.01, 0.2));
  start->callback([args] {
    nlohmann::json request{{"command", "start"}, {"target", args->target}};
    if (!args->region.empty()) {
      request["region"] = {{"x", args->region[0]}, {"y", args->region[1]}};
      if (args->radius > 0.0) request["region"]["radius"] = args->radius;
    }
    rhp::app::set_exit_code(send(*args, request));
  });
  for (const char* name : {"stop", "pause", "resume"}) {
    CLI::App* c = sub.add_subcommand(name, std::string(name) + " the running task");
    add_common(*c, *args);
    const std::string command = name;
    c->callback([args, command] { rhp::app::set_exit_code(send(*args, {{"command", command}})); });
  }
}

void setup_status(CLI::App& sub) {
  auto args = std::make_shared<CellArgs>();
  add_common(sub, *args);
  sub.add_flag("--json", args->json, "print the daemon's reply as JSON");
  sub.callback([args] { rhp::app::set_exit_code(send(*args, {{"command", "status"}})); });
}

const bool kCellRegistered = rhp::app::register_command(
    {"cell", "Command a running rhpd: start, stop, pause or resume a task", &setup_cell});
const bool kStatusRegistered =
    rhp::app::register_command({"status", "Health and progress of a running rhpd", &setup_status});

}  // namespace
