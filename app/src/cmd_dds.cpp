// `rhp dds echo` and `rhp dds send`: the cell's DDS topics from the command line (hal/dds).
//
//   rhp dds echo TOPIC [--domain N] [--count N] [--timeout S] [--config cell.yaml]
//       prints each sample of TOPIC (SceneState, PlannerDecision, ArmTelemetry, Command, Health)
//       as one JSON line; stops after --count samples (0: no limit) or --timeout seconds.
//       Exit 0: --count reached, or no --count and the timeout ended the run; 1: fewer than
//       --count samples within the timeout, or a DDS error.
//   rhp dds send start --region X Y [--radius R] | stop | pause
//       [--cell ID] [--issuer NAME] [--id N] [--domain N] [--timeout S] [--config cell.yaml]
//       writes one Command and waits until the daemon's reader acknowledged it. Exit 1 if no
//       reader matched or the acknowledgement did not come within --timeout.
// --config: a cell file whose `dds:` section (domain, cell id, interface, peers, security) is
// used; --domain and --cell override it.
#include <chrono>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "rhp/app/command.h"
#include "rhp/hal/dds/cell_bridge.h"
#include "rhp/lockfree/clock.h"

namespace {

namespace dds = rhp::hal::dds;
using nlohmann::json;

json scene_json(const rhp::scene::SceneState& scene) {
  json objects = json::array();
  for (const auto& o : scene.objects) {
    objects.push_back({{"id", o.id},
                       {"shape", rhp::scene::to_string(o.shape)},
                       {"size", {o.size_x, o.size_y, o.height}},
                       {"pose", {o.x, o.y, o.z, o.yaw}},
                       {"is_target", o.is_target},
                       {"dropped", o.dropped}});
  }
  const auto& g = scene.gripper;
  return {
      {"table", {scene.table_size_x, scene.table_size_y}},
      {"region", {{"x", scene.region_x}, {"y", scene.region_y}, {"radius", scene.region_radius}}},
      {"objects", objects},
      {"gripper",
       {{"x", g.x},
        {"y", g.y},
        {"yaw", g.yaw},
        {"jaw_gap", g.jaw_gap},
        {"jaw_closed", g.jaw_closed},
        {"grasped", g.grasped}}},
      {"finger_length", scene.finger_length},
      {"finger_width", scene.finger_width},
      {"jaw_open_gap", scene.jaw_open_gap}};
}

json to_json(const dds::SceneSample& s) {
  return {{"topic", "SceneState"},
          {"cell_id", s.cell_id},
          {"stamp_ns", s.stamp_ns},
          {"sequence", s.sequence},
          {"scene", scene_json(s.scene)}};
}

json to_json(const dds::DecisionSample& s) {
  json predicted = json::array();
  for (const auto& scene : s.predicted) predicted.push_back(scene_json(scene));
  return {{"topic", "PlannerDecision"},
          {"cell_id", s.cell_id},
          {"stamp_ns", s.stamp_ns},
          {"sequence", s.sequence},
          {"request_id", s.request_id},
          {"action",
           {{"dx", s.action.dx},
            {"dy", s.action.dy},
            {"dyaw", s.action.dyaw},
            {"jaw", rhp::scene::to_string(s.action.jaw)}}},
          {"score", s.score},
          {"rollouts", s.rollouts},
          {"predicted", predicted}};
}

json to_json(const dds::TelemetrySample& s) {
  json joints = json::array();
  for (const auto& j : s.joints) {
    joints.push_back({{"name", j.name},
                      {"position", j.position},
                      {"velocity", j.velocity},
                      {"target", j.target},
                      {"statusword", j.statusword},
                      {"drive_state", j.drive_state},
                      {"fault", j.fault}});
  }
  return {{"topic", "ArmTelemetry"},
          {"cell_id", s.cell_id},
          {"stamp_ns", s.stamp_ns},
          {"sequence", s.sequence},
          {"joints", joints},
          {"loop",
           {{"cycles", s.loop.cycles},
            {"overruns", s.loop.overruns},
            {"missed_cycles", s.loop.missed_cycles},
            {"period_p50_us", s.loop.period_p50_us},
            {"period_p99_us", s.loop.period_p99_us},
            {"period_max_us", s.loop.period_max_us},
            {"jitter_max_us", s.loop.jitter_max_us}}}};
}

json to_json(const dds::CommandSample& s) {
  json out = {{"topic", "Command"},     {"cell_id", s.cell_id},
              {"issuer", s.issuer},     {"command_id", s.command_id},
              {"stamp_ns", s.stamp_ns}, {"kind", dds::to_string(s.kind)}};
  if (s.kind == dds::CommandKind::kStart) {
    out["region"] = {{"x", s.region_x}, {"y", s.region_y}, {"radius", s.region_radius}};
  }
  return out;
}

json to_json(const dds::HealthSample& s) {
  return {{"topic", "Health"},      {"cell_id", s.cell_id},   {"component", s.component},
          {"stamp_ns", s.stamp_ns}, {"sequence", s.sequence}, {"level", dds::to_string(s.level)},
          {"detail", s.detail}};
}

struct CommonArgs {
  std::string config;
  int domain = -1;  ///< -1: from --config (or the default)
  double timeout_s = 5.0;
};

dds::DdsSettings settings_from(const CommonArgs& args) {
  dds::DdsSettings settings =
      args.config.empty() ? dds::DdsSettings{} : dds::load_dds_settings(args.config);
  if (args.domain >= 0) settings.domain_id = args.domain;
  return settings;
}

void add_common(CLI::App& sub, CommonArgs& args) {
  sub.add_option("--config", args.config, "cell file whose dds: section is used")
      ->check(CLI::ExistingFile);
  sub.add_option("--domain", args.domain, "DDS domain id (overrides --config)")
      ->check(CLI::Range(0, 230));
  sub.add_option("--timeout", args.timeout_s, "seconds to wait")->check(CLI::Range(0.01, 86400.0));
}

struct EchoArgs {
  CommonArgs common;
  std::string topic;
  int count = 0;
};

template <class Sample>
int echo(dds::Participant& participant, const EchoArgs& args) {
  dds::Subscription<Sample> subscription(participant);
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                       std::chrono::duration<double>(args.common.timeout_s));
  int printed = 0;
  while (args.count == 0 || printed < args.count) {
    const auto left = end - std::chrono::steady_clock::now();
    if (left <= std::chrono::steady_clock::duration::zero()) break;
    if (!subscription.wait(std::chrono::duration_cast<std::chrono::nanoseconds>(left).count())) {
      continue;
    }
    dds::Taken<Sample> taken = subscription.take();
    for (const std::string& reason : taken.malformed) {
      std::cerr << "rhp dds echo: malformed " << args.topic << " sample: " << reason << "\n";
    }
    if (!taken.status.ok()) {
      std::cerr << "rhp dds echo: " << taken.status.message << "\n";
      return 1;
    }
    for (const Sample& sample : taken.samples) {
      if (args.count != 0 && printed >= args.count) break;
      std::cout << to_json(sample).dump() << "\n" << std::flush;
      ++printed;
    }
  }
  if (args.count != 0 && printed < args.count) {
    std::cerr << "rhp dds echo: " << printed << " of " << args.count << " " << args.topic
              << " samples within " << args.common.timeout_s << " s\n";
    return 1;
  }
  return 0;
}

int run_echo(const EchoArgs& args) {
  try {
    const dds::TopicKind kind = dds::topic_from_name(args.topic);
    dds::Participant participant(settings_from(args.common));
    switch (kind) {
      case dds::TopicKind::kScene:
        return echo<dds::SceneSample>(participant, args);
      case dds::TopicKind::kDecision:
        return echo<dds::DecisionSample>(participant, args);
      case dds::TopicKind::kTelemetry:
        return echo<dds::TelemetrySample>(participant, args);
      case dds::TopicKind::kCommand:
        return echo<dds::CommandSample>(participant, args);
      case dds::TopicKind::kHealth:
        return echo<dds::HealthSample>(participant, args);
    }
  } catch (const std::exception& e) {
    std::cerr << "rhp dds echo: " << e.what() << "\n";
  }
  return 1;
}

struct SendArgs {
  CommonArgs common;
  std::string cell;
  std::string issuer = "rhp-cli";
  std::uint64_t id = 0;  ///< 0: the realtime clock in ns (unique per issuer in practice)
  std::vector<double> region;
  double radius = 0.05;
};

int run_send(const SendArgs& args, dds::CommandKind kind) {
  try {
    const dds::DdsSettings settings = settings_from(args.common);
    dds::CommandSample command;
    command.cell_id = args.cell.empty() ? settings.cell_id : args.cell;
    command.issuer = args.issuer;
    command.command_id =
        args.id != 0 ? args.id : static_cast<std::uint64_t>(rhp::lockfree::realtime_now_ns());
    command.stamp_ns = rhp::lockfree::monotonic_now_ns();
    command.kind = kind;
    if (kind == dds::CommandKind::kStart) {
      command.region_x = args.region.at(0);
      command.region_y = args.region.at(1);
      command.region_radius = args.radius;
    }
    const std::string problem = dds::validate_command(command, command.cell_id, {});
    if (!problem.empty()) {
      std::cerr << "rhp dds send: refused before sending: " << problem << "\n";
      return 2;
    }
    dds::Participant participant(settings);
    dds::Publication<dds::CommandSample> publication(participant);
    const auto timeout = std::chrono::duration<double>(args.common.timeout_s);
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(timeout);
    while (publication.writer().matched_readers() == 0) {
      if (std::chrono::steady_clock::now() > end) {
        std::cerr << "rhp dds send: no Command reader on domain " << settings.domain_id
                  << " within " << args.common.timeout_s << " s (is rhpd publishing on DDS?)\n";
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    const dds::DdsResult written = publication.publish(command);
    if (!written.ok()) {
      std::cerr << "rhp dds send: " << written.message << "\n";
      return 1;
    }
    const auto left =
        std::chrono::duration_cast<std::chrono::nanoseconds>(end - std::chrono::steady_clock::now())
            .count();
    const dds_return_t acked =
        dds_wait_for_acks(publication.writer().handle(), std::max<std::int64_t>(left, 1'000'000));
    if (acked < 0) {
      std::cerr << "rhp dds send: dds_wait_for_acks: " << dds_strretcode(acked) << "\n";
      return 1;
    }
    std::cout << to_json(command).dump() << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "rhp dds send: " << e.what() << "\n";
    return 1;
  }
}

void setup_dds(CLI::App& sub) {
  sub.require_subcommand(1);
  auto echo_args = std::make_shared<EchoArgs>();
  CLI::App* echo_cmd = sub.add_subcommand("echo", "print each sample of a topic as a JSON line");
  echo_cmd
      ->add_option("topic", echo_args->topic,
                   "SceneState, PlannerDecision, ArmTelemetry, "
                   "Command or Health")
      ->required();
  add_common(*echo_cmd, echo_args->common);
  echo_cmd->add_option("--count", echo_args->count, "stop after N samples (0: no limit)")
      ->check(CLI::Range(0, 1000000000));
  echo_cmd->callback([echo_args] { rhp::app::set_exit_code(run_echo(*echo_args)); });

  CLI::App* send = sub.add_subcommand("send", "send one Command to the cell's daemon");
  send->require_subcommand(1);
  auto send_args = std::make_shared<SendArgs>();
  const auto add_send_options = [send_args](CLI::App& c) {
    add_common(c, send_args->common);
    c.add_option("--cell", send_args->cell, "cell id (default: --config's dds.cell_id)");
    c.add_option("--issuer", send_args->issuer, "who sends the command");
    c.add_option("--id", send_args->id, "command id (default: from the clock)")
        ->check(CLI::Range(static_cast<std::uint64_t>(1), UINT64_MAX));
  };
  CLI::App* start = send->add_subcommand("start", "start a task: bring the target to a region");
  add_send_options(*start);
  start->add_option("--region", send_args->region, "region centre X Y (m, table frame)")
      ->expected(2)
      ->required();
  start->add_option("--radius", send_args->radius, "region radius (m)");
  start->callback(
      [send_args] { rhp::app::set_exit_code(run_send(*send_args, dds::CommandKind::kStart)); });
  for (const auto& [name, kind] :
       {std::pair{"stop", dds::CommandKind::kStop}, std::pair{"pause", dds::CommandKind::kPause}}) {
    CLI::App* c = send->add_subcommand(name, std::string(name) + " the running task");
    add_send_options(*c);
    const dds::CommandKind command_kind = kind;
    c->callback(
        [send_args, command_kind] { rhp::app::set_exit_code(run_send(*send_args, command_kind)); });
  }
}

const bool kDdsRegistered = rhp::app::register_command(
    {"dds", "The cell's DDS topics: echo a topic, send a command", &setup_dds});

}  // namespace
