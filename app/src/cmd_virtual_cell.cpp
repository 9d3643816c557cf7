// `rhp virtual-cell`: the stand-in for the real world. The arm's drives (as `rhp virtual-arm`,
// with its fault-injection channel) plus a table world whose tool follows the drives' joint
// positions through the arm's kinematics, with physics perturbed from the planner's model
// (rhp/app/cell_world.h). Its scene socket serves observations of that world
// (rhp/app/virtual_cell.h); rhpd reads it with `daemon.scene_source: virtual-cell`. With
// --camera-socket, the cell's camera (hal/camera/virtual_camera.h: the camera file's mount,
// rate, noise and blur) renders the world at its rate and serves the frames there
// (hal/camera/frame_socket.h); rhpd reads them with `daemon.camera_source: socket`.
//
//   rhp virtual-cell --config config/cell.yaml --iface vcan0 --scene-socket /run/rhpd/cell.sock
//   rhp virtual-cell --iface loop:demo --control arm1 --fifo-priority 70 --task-seed 11
//   rhp virtual-cell --iface loop:demo --camera-socket /run/rhpd/camera.sock
#include <poll.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <iostream>
#include <memory>
#include <thread>

#include "rhp/app/cell_world.h"
#include "rhp/app/command.h"
#include "rhp/app/control_socket.h"
#include "rhp/app/virtual_cell.h"
#include "rhp/config/reader.h"
#include "rhp/hal/arm/arm_config.h"
#include "rhp/hal/arm/joint_drives.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame_socket.h"
#include "rhp/hal/camera/frame_source.h"
#include "rhp/hal/can/bus.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"
#include "rhp/rt/rt_setup.h"

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_cell_signal(int /*signal*/) {
  g_stop.store(true);
}

struct Options {
  std::string iface;
  std::string config;
  std::string control;
  std::string scene_socket = "/run/rhpd/virtual-cell.sock";
  std::string camera_socket;  ///< empty: no camera
  std::string camera_file;    ///< the camera's description (config/camera.yaml)
  int task_seed = 1;
  int fifo_priority = 0;
};

int run_virtual_cell(const Options& o) {
  using namespace rhp;
  hal::canopen::CanCellConfig can = hal::canopen::load_can_config(o.config);
  if (!o.iface.empty()) can.interface = o.iface;
  const hal::arm::ArmConfig arm_config = hal::arm::load_arm_config(o.config);
  const app::CellWorldOptions world_options =
      app::cell_world_options(o.config, static_cast<std::uint64_t>(o.task_seed));
  auto bus = hal::can::open_bus(can.interface, hal::can::BusSelection::kAuto,
                                [](const std::string& line) { std::cerr << line << "\n"; });
  hal::virtual_arm::VirtualArm arm(can, std::move(bus), o.control);
  // Joint positions come in drives: order; the arm's joints by name.
  const std::array<std::size_t, hal::arm::kJointCount> drive_of_joint =
      hal::arm::drive_of_each_joint(can.drives);
  const hal::arm::ArmModel model = arm_config.model;
  app::CellWorld world(world_options, [&](hal::arm::JointVector& q) {
    const std::vector<double> counts = arm.positions();
    for (std::size_t j = 0; j < hal::arm::kJointCount; ++j)
      q[j] = model.from_counts(static_cast<hal::arm::Joint>(j),
                               static_cast<std::int32_t>(counts[drive_of_joint[j]]));
    return true;
  });
  app::ControlServer server(o.scene_socket);
  // The camera: loaded before any thread starts, so that a bad file refuses the start.
  std::unique_ptr<hal::camera::FrameServer> frames;
  std::unique_ptr<hal::camera::VirtualCameraSource> camera;
  if (!o.camera_socket.empty()) {
    const hal::camera::CameraConfig camera_config = hal::camera::load_camera_config(o.camera_file);
    const double sx = world_options.sim.world.table_size_x;
    const double sy = world_options.sim.world.table_size_y;
    camera = std::make_unique<hal::camera::VirtualCameraSource>(
        camera_config,
        [&world, sx, sy] {
          scene::SceneState truth;
          if (!world.truth(truth)) {  // the table is clear
            truth = scene::SceneState{};
            truth.table_size_x = sx;
            truth.table_size_y = sy;
          }
          return truth;
        },
        lockfree::monotonic_clock(), static_cast<std::uint64_t>(o.task_seed) + 1);
    frames = std::make_unique<hal::camera::FrameServer>(o.camera_socket);
  }

  struct sigaction sa {};
  sa.sa_handler = on_cell_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::atomic<bool> arm_failed{false};
  std::thread drives([&] {
    // Only the drives run at real-time priority: their answers are what the master times.
    if (o.fifo_priority > 0) {
      const rt::RtStepResult r = rt::set_fifo_priority(o.fifo_priority);
      std::cerr << "rhp.virtual-cell: drives " << (r.ok ? "at SCHED_FIFO " : "at normal priority: ")
                << (r.ok ? std::to_string(o.fifo_priority) : r.message) << "\n";
    }
    try {
      arm.run(g_stop);
    } catch (const std::exception& e) {
      std::cerr << "rhp virtual-cell: drives: " << e.what() << "\n";
      arm_failed.store(true);
      g_stop.store(true);
    }
  });
  world.start();
  std::thread camera_thread;
  if (camera) {
    // Renders at the camera's rate on the monotonic clock (the runtime clock of rhpd reading
    // the frames); a frame no client takes in time is dropped by the server, not queued.
    camera_thread = std::thread([&] {
      // Rendering is the heaviest work here and the least urgent: below the world's stepping
      // (nice 10), so that the world and the drives' readers are not kept waiting for a core.
      (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
      while (!g_stop.load()) {
        const hal::camera::FrameResult r = camera->next(100'000'000);
        if (r.status == hal::camera::FrameStatus::kFrame) frames->publish(r.frame);
      }
    });
  }
  std::cerr << "rhp.virtual-cell: " << can.drives.size() << " drives on "
            << can.interface << (o.control.empty() ? "" : ", control channel '" + o.control + "'")
            << ", scene socket " << server.path()
            << (frames ? ", camera socket " + frames->path() : std::string()) << ", task seed "
            << o.task_seed << "\n";
  while (!g_stop.load()) {
    std::vector<pollfd> fds;
    for (const int fd : server.poll_fds()) fds.push_back({fd, POLLIN, 0});
    (void)poll(fds.data(), fds.size(), 50);
    server.serve([&](const nlohmann::json& request) {
      return app::handle_virtual_cell_request(world, request);
    });
  }
  if (camera_thread.joinable()) camera_thread.join();
  world.stop();
  drives.join();
  const app::CellWorldStats s = world.stats();
  std::cerr << "rhp.virtual-cell: stopped (" << s.steps << " world steps, " << s.late_periods
            << " late, " << s.dropped_periods << " dropped)\n";
  return arm_failed.load() ? 1 : 0;
}

void setup(CLI::App& sub) {
  auto opts = std::make_shared<Options>();
  opts->config = rhp::config::default_config_dir() + "/cell.yaml";
  sub.add_option("--config", opts->config, "cell description (can:, drives:, arm:, gripper:)");
  sub.add_option("--iface", opts->iface,
                 "CAN interface (overrides can.interface); loop:<name> = loopback bus");
  sub.add_option("--control", opts->control, "name of the drives' fault-injection channel");
  sub.add_option("--scene-socket", opts->scene_socket, "Unix socket of the scene service");
  opts->camera_file = rhp::config::default_config_dir() + "/camera.yaml";
  sub.add_option("--camera-socket", opts->camera_socket,
                 "render the cell's camera and serve its frames on this Unix socket");
  sub.add_option("--camera", opts->camera_file, "the camera's description (camera: section)");
  sub.add_option("--task-seed", opts->task_seed, "task k laid out is the generator's (seed, k)")
      ->check(CLI::Range(0, 2147483647));
  sub.add_option("--fifo-priority", opts->fifo_priority,
                 "run the drives at SCHED_FIFO with this priority (1..99) if permitted")
      ->check(CLI::Range(0, 99));
  sub.callback([opts] {
    try {
      rhp::app::set_exit_code(run_virtual_cell(*opts));
    } catch (const std::exception& e) {
      std::cerr << "rhp virtual-cell: " << e.what() << "\n";
      rhp::app::set_exit_code(2);
    }
  });
}

const bool kRegistered = rhp::app::register_command(
    {"virtual-cell",
     "Emulate the robot cell: the arm's drives on a CAN interface and a table world that follows "
     "them, with a scene service",
     &setup});

}  // namespace
