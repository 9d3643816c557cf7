#include "rhp/app/closed_loop.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "rhp/app/child_process.h"
#include "rhp/app/control_socket.h"

namespace rhp::app {

namespace {

std::string sibling(const std::string& name) {
  return (std::filesystem::read_symlink("/proc/self/exe").parent_path() / name).string();
}

}  // namespace

ClosedLoopResult run_closed_loop(const ClosedLoopOptions& o) {
  namespace fs = std::filesystem;
  static std::atomic<int> runs{0};
  fs::create_directories(o.out_dir);
  const auto started = std::chrono::steady_clock::now();
  // One bus and fault-injection channel per run: runs of one process follow each other.
  const std::string run = std::to_string(getpid()) + "-" + std::to_string(runs++);
  const std::string bus = "loop:cl-" + run;
  const std::string control = "cl-" + run;
  const std::string socket = fs::absolute(o.out_dir + "/rhpd.sock").string();
  const std::string scene_socket = fs::absolute(o.out_dir + "/virtual-cell.sock").string();
  const std::string camera_socket = fs::absolute(o.out_dir + "/camera.sock").string();
  const std::string rhp = fs::read_symlink("/proc/self/exe").string();
  const std::string where = o.label + " in " + o.out_dir;

  ChildProcess cell({rhp, "virtual-cell", "--iface", bus, "--config", o.cell, "--control", control,
                     "--scene-socket", scene_socket, "--camera-socket", camera_socket,
                     "--task-seed", std::to_string(o.seed), "--fifo-priority", "70"},
                    {o.out_dir + "/virtual_cell.log", true, 0});
  for (int attempt = 0; !fs::exists(scene_socket) || !fs::exists(camera_socket); ++attempt) {
    if (!cell.running() || attempt > 300)
      throw std::runtime_error(where + ": rhp virtual-cell did not come up; see " + o.out_dir +
                               "/virtual_cell.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::vector<std::string> argv = {sibling("rhpd"),
                                   "--config",
                                   o.cell,
                                   "--iface",
                                   bus,
                                   "--socket",
                                   socket,
                                   "--scene-source",
                                   "virtual-cell",
                                   "--virtual-cell-socket",
                                   scene_socket,
                                   "--observation",
                                   o.observation,
                                   "--camera-source",
                                   "socket",
                                   "--camera-socket",
                                   camera_socket,
                                   "--summary",
                                   o.out_dir + "/rhpd_summary.json",
                                   "--sessions-dir",
                                   o.out_dir + "/sessions",
                                   "--task-seed",
                                   std::to_string(o.seed),
                                   "--rt-policy",
                                   "warn"};
  if (o.videos) {
    argv.emplace_back("--video");
    argv.push_back(o.out_dir + "/videos");
  }
  argv.insert(argv.end(), o.rhpd_args.begin(), o.rhpd_args.end());
  ChildProcess daemon(argv, {o.out_dir + "/rhpd.log", true, 0});

  ClosedLoopResult result;
  auto status = [&]() { return control_request(socket, {{"command", "status"}}, 10000); };
  nlohmann::json s;
  for (int attempt = 0;; ++attempt) {
    if (!daemon.running())
      throw std::runtime_error(where + ": rhpd exited before it was ready; see " + o.out_dir +
                               "/rhpd.log");
    try {
      s = status();
      if (s.value("state", "") == "idle") break;
    } catch (const ControlSocketError&) {
    }
    if (attempt > 300)
      throw std::runtime_error(where + ": rhpd not ready within 30 s; see " + o.out_dir +
                               "/rhpd.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  result.ready_ms = s.value("ready_ms", -1.0);

  for (int k = 0; k < o.tasks; ++k) {
    const nlohmann::json reply = control_request(socket, {{"command", "start"}});
    if (!reply.value("ok", false))
      throw std::runtime_error(
          where + ": start refused: " + reply.value("error", std::string("no reason given")));
    for (;;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
      if (!daemon.running())
        throw std::runtime_error(where + ": rhpd exited during task " + std::to_string(k) +
                                 "; see " + o.out_dir + "/rhpd.log");
      s = status();
      const nlohmann::json& current = s["tasks"]["current"];
      const int actions =
          current.is_null() ? s["tasks"]["last"].value("actions", 0) : current.value("actions", 0);
      if (o.progress) o.progress(k, actions, s);
      if (current.is_null() && s["tasks"].value("started", 0) == k + 1) break;
    }
    result.tasks.push_back(s["tasks"]["last"]);
  }
  result.rhpd_exit = daemon.terminate(30.0);
  cell.terminate(5.0);
  try {
    std::ifstream(o.out_dir + "/rhpd_summary.json") >> result.summary;
  } catch (const std::exception&) {
    throw std::runtime_error(where + ": rhpd wrote no readable summary; see " + o.out_dir +
                             "/rhpd.log");
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace rhp::app
