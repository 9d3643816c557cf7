// `rhp dds echo` and `rhp dds send` as a user runs them, against a CellBridge in this process
// (loopback, one domain per case).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <future>
#include <nlohmann/json.hpp>
#include <string>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

namespace rhp::hal::dds {
namespace {

using testing::loopback_settings;
using testing::wait_until;

struct CliRun {
  int exit_code = -1;
  std::string output;
};

/// Runs `rhp <arguments>` (stderr into the output) and waits for it.
CliRun rhp(const std::string& arguments) {
  const std::string command = std::string(RHP_BIN) + " " + arguments + " 2>&1";
  CliRun run;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) run.output += buffer;
  const int status = ::pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

TEST(DdsCli, EchoPrintsTheCurrentSceneAsOneJsonLine) {
  CellBridge bridge(loopback_settings(186, "cell-cli"));
  scene::SceneState scene;
  scene::SceneObject target;
  target.x = 0.125;
  target.id = 4;
  target.is_target = true;
  scene.objects.push_back(target);
  ASSERT_TRUE(bridge.publish_scene(77, scene).ok());
  const CliRun run = rhp("dds echo SceneState --domain 186 --count 1 --timeout 8");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto line = nlohmann::json::parse(run.output.substr(0, run.output.find('\n')));
  EXPECT_EQ(line["topic"], "SceneState");
  EXPECT_EQ(line["cell_id"], "cell-cli");
  EXPECT_EQ(line["stamp_ns"], 77);
  EXPECT_EQ(line["sequence"], 1);
  ASSERT_EQ(line["scene"]["objects"].size(), 1U);
  EXPECT_EQ(line["scene"]["objects"][0]["id"], 4);
  EXPECT_DOUBLE_EQ(line["scene"]["objects"][0]["pose"][0].template get<double>(), 0.125);
}

TEST(DdsCli, SendDeliversAValidatedCommandToTheBridge) {
  CellBridge bridge(loopback_settings(187));
  auto sent = std::async(std::launch::async, [] {
    return rhp(
        "dds send start --region 0.1 -0.05 --radius 0.04 --domain 187 --issuer tester --id 42 "
        "--timeout 8");
  });
  std::vector<ReceivedCommand> received;
  ASSERT_TRUE(wait_until(
      [&] {
        for (auto& c : bridge.take_commands()) received.push_back(std::move(c));
        return !received.empty();
      },
      std::chrono::milliseconds(9000)));
  const CliRun run = sent.get();
  EXPECT_EQ(run.exit_code, 0) << run.output;
  ASSERT_EQ(received.size(), 1U);
  EXPECT_TRUE(received[0].accepted) << received[0].rejection;
  EXPECT_EQ(received[0].command.issuer, "tester");
  EXPECT_EQ(received[0].command.command_id, 42U);
  EXPECT_EQ(received[0].command.kind, CommandKind::kStart);
  EXPECT_DOUBLE_EQ(received[0].command.region_y, -0.05);
  EXPECT_DOUBLE_EQ(received[0].command.region_radius, 0.04);
}

TEST(DdsCli, InvalidCommandIsRefusedBeforeSending) {
  CellBridge bridge(loopback_settings(188));
  const CliRun run = rhp("dds send start --region 2.0 0 --domain 188 --timeout 2");
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_NE(run.output.find("centre"), std::string::npos) << run.output;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(bridge.take_commands().empty());
}

TEST(DdsCli, UnknownTopicIsAnErrorListingTheTopics) {
  const CliRun unknown = rhp("dds echo Scene --domain 189 --timeout 1");
  EXPECT_EQ(unknown.exit_code, 1) << unknown.output;
  EXPECT_NE(unknown.output.find("PlannerDecision"), std::string::npos) << unknown.output;
}

TEST(DdsCli, TooFewSamplesWithinTheTimeoutIsAnError) {
  const CliRun silent = rhp("dds echo Health --domain 189 --count 1 --timeout 0.5");
  EXPECT_EQ(silent.exit_code, 1) << silent.output;
  EXPECT_NE(silent.output.find("0 of 1 Health samples"), std::string::npos) << silent.output;
}

TEST(DdsCli, SendWithoutADaemonIsAnError) {
  const CliRun no_daemon = rhp("dds send stop --domain 189 --timeout 0.5");
  EXPECT_EQ(no_daemon.exit_code, 1) << no_daemon.output;
  EXPECT_NE(no_daemon.output.find("no Command reader"), std::string::npos) << no_daemon.output;
}

TEST(DdsCli, SecureObserverEchoesButCannotSend) {
  const std::string dir =
      ::testing::TempDir() + "rhp_dds_cli_security_" + std::to_string(::getpid());
  ASSERT_EQ(
      std::system((std::string(RHP_SOURCE_DIR) + "/tools/dds_security.sh '" + dir + "' > /dev/null")
                      .c_str()),
      0);
  DdsSettings daemon_settings = load_dds_settings(dir + "/daemon.yaml");
  daemon_settings.domain_id = 179;
  CellBridge bridge(daemon_settings);
  scene::SceneState scene;
  scene.objects.emplace_back();
  ASSERT_TRUE(bridge.publish_scene(11, scene).ok());
  const CliRun echo = rhp("dds echo SceneState --config '" + dir +
                          "/observer.yaml' --domain 179 --count 1 "
                          "--timeout 8");
  EXPECT_EQ(echo.exit_code, 0) << echo.output;
  EXPECT_NE(echo.output.find("\"stamp_ns\":11"), std::string::npos) << echo.output;
  const CliRun send =
      rhp("dds send stop --config '" + dir + "/observer.yaml' --domain 179 --timeout 2");
  EXPECT_EQ(send.exit_code, 1) << send.output;
  EXPECT_NE(send.output.find("dds_create_writer"), std::string::npos) << send.output;
  EXPECT_TRUE(bridge.take_commands().empty());
  (void)std::system(("rm -rf '" + dir + "'").c_str());
}

}  // namespace
}  // namespace rhp::hal::dds
