// rhpd's configuration and command interface: the daemon sections of the cell file (good and
// bad fixtures), and the control socket's protocol (replies, refusals of bad input, bounds).
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "rhp/app/control_socket.h"
#include "rhp/app/daemon_config.h"
#include "rhp/config/reader.h"
#include "rhp/heuristic/default_models.h"

namespace {

using rhp::app::control_request;
using rhp::app::ControlServer;
using rhp::app::ControlSocketError;
using rhp::config::ConfigError;

const std::string kShippedCell = rhp::config::default_config_dir() + "/cell.yaml";

/// A copy of the shipped cell file with each (from, to) text replacement made once (the test
/// fails if a `from` is not there), written to a scratch file whose path is returned.
std::string derived_cell(const std::string& name,
                         const std::vector<std::pair<std::string, std::string>>& edits) {
  std::ifstream in(kShippedCell);
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  for (const auto& [from, to] : edits) {
    const std::size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << "the shipped cell has no '" << from << "'";
    if (at != std::string::npos) s.replace(at, from.size(), to);
  }
  const std::string path = "/tmp/rhp-test-" + name + "-" + std::to_string(getpid()) + ".yaml";
  std::ofstream(path) << s;
  return path;
}

std::string message_of(const std::string& path) {
  try {
    (void)rhp::app::load_daemon_settings(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(DaemonConfig, TheShippedCellFileLoadsWithItsDocumentedDefaults) {
  const auto s = rhp::app::load_daemon_settings(kShippedCell);
  const rhp::app::DaemonConfig defaults;
  EXPECT_EQ(s.daemon.socket_path, defaults.socket_path);
  EXPECT_EQ(s.daemon.log_level, rhp::app::DaemonLogLevel::kInfo);
  EXPECT_DOUBLE_EQ(s.daemon.loop_stall_ms, defaults.loop_stall_ms);
  EXPECT_EQ(s.planner.heuristic, "scripted");
  EXPECT_EQ(s.planner.action_space, "continuous");
  EXPECT_EQ(s.planner.rollouts, 8);
  EXPECT_EQ(s.planner.horizon, 4);
  EXPECT_EQ(s.executive.executive.lead_ns, 100'000'000);
  EXPECT_EQ(s.executive.planner.threads, 1);
}

TEST(DaemonConfig, EveryKeyIsRead) {
  const auto s = rhp::app::load_daemon_settings(derived_cell(
      "good", {{"socket: /run/rhpd/control.sock", "socket: /tmp/rhpd-test.sock"},
               {"log_level: info", "log_level: debug"},
               {"safe_stop_timeout_s: 10", "safe_stop_timeout_s: 3"},
               {"loop_stall_ms: 500", "loop_stall_ms: 200"},
               {"task_seed: 1", "task_seed: 7"},
               {"home_speed_fraction: 0.5", "home_speed_fraction: 0.25"},
               {"action_space: continuous", "action_space: discrete"},
               {"rollouts: 8", "rollouts: 16"},
               {"horizon: 4", "horizon: 3"},
               {"scene_source: simulated", "scene_source: virtual-cell"},
               {"virtual_cell_socket: /run/rhpd/virtual-cell.sock",
                "virtual_cell_socket: /tmp/cell-test.sock"},
               {"allow_fault_injection: false", "allow_fault_injection: true"},
               {"record: true", "record: false"},
               {"sessions_dir: /var/lib/rhpd/sessions", "sessions_dir: /tmp/s"},
               {"observation: camera", "observation: ground-truth"},
               {"camera_source: virtual", "camera_source: socket"},
               {"camera_socket: /run/rhpd/camera.sock", "camera_socket: /tmp/cam.sock"},
               {"camera_device: /dev/video0", "camera_device: /dev/video2"},
               {"camera_file: camera.yaml", "camera_file: /etc/rhp/camera.yaml"},
               {"calibration_file: \"\"", "calibration_file: /etc/rhp/cal.yaml"}}));
  EXPECT_EQ(s.daemon.observation, rhp::app::ObservationKind::kGroundTruth);
  EXPECT_EQ(s.daemon.camera_source, rhp::app::CameraKind::kSocket);
  EXPECT_EQ(s.daemon.camera_socket, "/tmp/cam.sock");
  EXPECT_EQ(s.daemon.camera_device, "/dev/video2");
  EXPECT_EQ(s.daemon.camera_file, "/etc/rhp/camera.yaml");
  EXPECT_EQ(s.daemon.calibration_file, "/etc/rhp/cal.yaml");
  EXPECT_FALSE(s.daemon.record);
  EXPECT_EQ(s.daemon.sessions_dir, "/tmp/s");
  EXPECT_EQ(s.daemon.scene_source, rhp::app::SceneSourceKind::kVirtualCell);
  EXPECT_EQ(s.daemon.virtual_cell_socket, "/tmp/cell-test.sock");
  EXPECT_TRUE(s.daemon.allow_fault_injection);
  EXPECT_EQ(s.daemon.socket_path, "/tmp/rhpd-test.sock");
  EXPECT_EQ(s.daemon.log_level, rhp::app::DaemonLogLevel::kDebug);
  EXPECT_DOUBLE_EQ(s.daemon.safe_stop_timeout_s, 3.0);
  EXPECT_DOUBLE_EQ(s.daemon.loop_stall_ms, 200.0);
  EXPECT_EQ(s.daemon.task_seed, 7u);
  EXPECT_DOUBLE_EQ(s.daemon.home_speed_fraction, 0.25);
  EXPECT_EQ(s.planner.action_space, "discrete");
  EXPECT_EQ(s.planner.rollouts, 16);
  EXPECT_EQ(s.planner.horizon, 3);
}

// `heuristic: default` is the shipped model of the cell's action space, named by its path.
TEST(DaemonConfig, TheDefaultHeuristicIsTheShippedModelOfTheActionSpace) {
  const auto s = rhp::app::load_daemon_settings(
      derived_cell("default-model", {{"heuristic: scripted", "heuristic: default"},
                                     {"action_space: continuous", "action_space: discrete"}}));
  EXPECT_EQ(s.planner.heuristic,
            rhp::heuristic::default_model_path(rhp::sim::ActionSpaceKind::kDiscrete));
  EXPECT_NE(s.planner.heuristic.find("discrete.model"), std::string::npos) << s.planner.heuristic;
}

TEST(DaemonConfig, AnOutOfRangeValueNamesItsKeyValueAndRange) {
  const std::string m = message_of(derived_cell("rollouts", {{"rollouts: 8", "rollouts: 0"}}));
  EXPECT_NE(m.find("planner.rollouts"), std::string::npos) << m;
  EXPECT_NE(m.find("4096"), std::string::npos) << m;
  EXPECT_NE(m.find("rhp-test-rollouts"), std::string::npos) << "names the file: " << m;
  const std::string stall =
      message_of(derived_cell("stall", {{"loop_stall_ms: 500", "loop_stall_ms: 5"}}));
  EXPECT_NE(stall.find("daemon.loop_stall_ms"), std::string::npos) << stall;
  const std::string source =
      message_of(derived_cell("source", {{"scene_source: simulated", "scene_source: camera"}}));
  EXPECT_NE(source.find("daemon.scene_source"), std::string::npos) << source;
  EXPECT_NE(source.find("virtual-cell"), std::string::npos) << "names the choices: " << source;
  const std::string record =
      message_of(derived_cell("record", {{"record: true", "record: sometimes"}}));
  EXPECT_NE(record.find("daemon.record"), std::string::npos) << record;
  const std::string dir = message_of(
      derived_cell("sessions", {{"sessions_dir: /var/lib/rhpd/sessions", "sessions_dir: \"\""}}));
  EXPECT_NE(dir.find("daemon.sessions_dir"), std::string::npos) << dir;
  const std::string observation =
      message_of(derived_cell("observation", {{"observation: camera", "observation: eyes"}}));
  EXPECT_NE(observation.find("daemon.observation"), std::string::npos) << observation;
  EXPECT_NE(observation.find("ground-truth"), std::string::npos) << observation;
  const std::string camera =
      message_of(derived_cell("camera", {{"camera_source: virtual", "camera_source: usb"}}));
  EXPECT_NE(camera.find("daemon.camera_source"), std::string::npos) << camera;
  EXPECT_NE(camera.find("v4l2"), std::string::npos) << "names the choices: " << camera;
  const std::string camera_socket = message_of(derived_cell(
      "camera-socket", {{"camera_socket: /run/rhpd/camera.sock", "camera_socket: \"\""}}));
  EXPECT_NE(camera_socket.find("daemon.camera_socket"), std::string::npos) << camera_socket;
}

TEST(DaemonConfig, TheShippedCellSeesThroughTheVirtualCamera) {
  const auto s = rhp::app::load_daemon_settings(kShippedCell);
  EXPECT_EQ(s.daemon.observation, rhp::app::ObservationKind::kCamera);
  EXPECT_EQ(s.daemon.camera_source, rhp::app::CameraKind::kVirtual);
  EXPECT_EQ(s.daemon.camera_file, "camera.yaml");
  EXPECT_TRUE(s.daemon.calibration_file.empty()) << "calibrates from the empty table";
}

TEST(DaemonConfig, TheShippedCellRecordsIntoTheServicesStateDirectory) {
  const auto s = rhp::app::load_daemon_settings(kShippedCell);
  EXPECT_TRUE(s.daemon.record);
  EXPECT_EQ(s.daemon.sessions_dir, "/var/lib/rhpd/sessions");  // StateDirectory=rhpd
}

TEST(DaemonConfig, FaultInjectionIsOffInTheShippedCell) {
  EXPECT_FALSE(rhp::app::load_daemon_settings(kShippedCell).daemon.allow_fault_injection);
  EXPECT_EQ(rhp::app::load_daemon_settings(kShippedCell).daemon.scene_source,
            rhp::app::SceneSourceKind::kSimulated);
}

TEST(DaemonConfig, TyposAreRefusedInSectionsAndAtTheTopLevel) {
  EXPECT_NE(message_of(derived_cell("typo", {{"loop_stall_ms: 500", "loop_stal_ms: 500"}}))
                .find("loop_stal_ms"),
            std::string::npos);
  EXPECT_NE(message_of(derived_cell("section", {{"\ndaemon:\n", "\ndeamon:\n"}})).find("deamon"),
            std::string::npos);
  // The budget of earlier versions is the executive's now: an old key is refused by name.
  EXPECT_NE(message_of(derived_cell("old", {{"  rollouts: 8", "  budget_ms: 100\n  rollouts: 8"}}))
                .find("budget_ms"),
            std::string::npos);
  const std::string m =
      message_of(derived_cell("space", {{"action_space: continuous", "action_space: hybrid"}}));
  EXPECT_NE(m.find("hybrid"), std::string::npos) << m;
  EXPECT_NE(m.find("continuous"), std::string::npos) << m;
}

std::string scratch_socket(const char* name) {
  return "/tmp/rhp-test-" + std::string(name) + "-" + std::to_string(getpid()) + ".sock";
}

/// Serves `server` on a thread until `stop`.
class Serving {
 public:
  Serving(ControlServer& server, ControlServer::Handler handler)
      : thread_([this, &server, handler] {
          while (!stop_.load()) {
            server.serve(handler);
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
          }
        }) {}
  ~Serving() {
    stop_.store(true);
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

nlohmann::json echo(const nlohmann::json& request) {
  if (request["command"] == "fail") throw std::runtime_error("handler failed on purpose");
  return {{"ok", true}, {"echo", request}};
}

int raw_connect(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  if (fd < 0 || connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) return -1;
  return fd;
}

std::string read_line(int fd) {
  std::string line;
  char c;
  pollfd p{fd, POLLIN, 0};
  while (poll(&p, 1, 5000) > 0 && read(fd, &c, 1) == 1) {
    if (c == '\n') return line;
    line += c;
  }
  return line;
}

TEST(ControlSocket, ARequestGetsTheHandlersReply) {
  const std::string path = scratch_socket("reply");
  ControlServer server(path);
  Serving serving(server, echo);
  const nlohmann::json reply = control_request(path, {{"command", "status"}, {"n", 3}});
  EXPECT_TRUE(reply.value("ok", false));
  EXPECT_EQ(reply["echo"]["n"], 3);
}

TEST(ControlSocket, HandlerErrorsAndBadRequestsBecomeErrorReplies) {
  const std::string path = scratch_socket("errors");
  ControlServer server(path);
  Serving serving(server, echo);
  const nlohmann::json failed = control_request(path, {{"command", "fail"}});
  EXPECT_FALSE(failed.value("ok", true));
  EXPECT_EQ(failed.value("error", std::string()), "handler failed on purpose");
  const nlohmann::json no_command = control_request(path, {{"verb", "status"}});
  EXPECT_FALSE(no_command.value("ok", true));
  EXPECT_NE(no_command.value("error", std::string()).find("command"), std::string::npos);

  // Malformed JSON on one connection: an error naming the byte, then the connection still works.
  const int fd = raw_connect(path);
  ASSERT_GE(fd, 0);
  const std::string bad = "{\"command\": \"status\",, }\n{\"command\": \"ping\"}\n";
  ASSERT_EQ(write(fd, bad.data(), bad.size()), static_cast<ssize_t>(bad.size()));
  const nlohmann::json first = nlohmann::json::parse(read_line(fd));
  EXPECT_FALSE(first.value("ok", true));
  EXPECT_NE(first.value("error", std::string()).find("byte 22"), std::string::npos) << first.dump();
  const nlohmann::json second = nlohmann::json::parse(read_line(fd));
  EXPECT_TRUE(second.value("ok", false));
  close(fd);
}

TEST(ControlSocket, AnOverlongRequestIsRefusedAndItsConnectionClosed) {
  const std::string path = scratch_socket("long");
  ControlServer server(path);
  Serving serving(server, echo);
  const int fd = raw_connect(path);
  ASSERT_GE(fd, 0);
  const std::string flood(ControlServer::kMaxLineBytes + 10000, 'x');
  std::size_t sent = 0;
  while (sent < flood.size()) {
    const ssize_t n = send(fd, flood.data() + sent, flood.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
  }
  const nlohmann::json reply = nlohmann::json::parse(read_line(fd));
  EXPECT_FALSE(reply.value("ok", true));
  EXPECT_NE(reply.value("error", std::string()).find("longer than"), std::string::npos);
  char c;
  pollfd p{fd, POLLIN, 0};
  ASSERT_GT(poll(&p, 1, 5000), 0);
  // Closed: end of file, or a reset when the server closed with the flood unread.
  EXPECT_LE(read(fd, &c, 1), 0) << "the server must close the connection";
  close(fd);
  // The server still serves others.
  EXPECT_TRUE(control_request(path, {{"command", "status"}}).value("ok", false));
}

TEST(ControlSocket, AStaleSocketFileIsReplacedALiveOneRefused) {
  const std::string path = scratch_socket("stale");
  {
    // A socket file nobody listens on: what a killed daemon leaves behind.
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    close(fd);
    ASSERT_EQ(access(path.c_str(), F_OK), 0);
  }
  ControlServer server(path);
  EXPECT_THROW(ControlServer second(path), ControlSocketError);
  Serving serving(server, echo);
  EXPECT_TRUE(control_request(path, {{"command", "status"}}).value("ok", false));
}

TEST(ControlSocket, NobodyListeningIsAClearError) {
  const std::string path = scratch_socket("nobody");
  try {
    (void)control_request(path, {{"command", "status"}}, 200);
    FAIL() << "expected ControlSocketError";
  } catch (const ControlSocketError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(ControlSocket, ASilentServerTimesOut) {
  const std::string path = scratch_socket("silent");
  ControlServer server(path);  // listening, never served
  try {
    (void)control_request(path, {{"command", "status"}}, 200);
    FAIL() << "expected ControlSocketError";
  } catch (const ControlSocketError& e) {
    EXPECT_NE(std::string(e.what()).find("did not reply within 200 ms"), std::string::npos)
        << e.what();
  }
}

}  // namespace
