// DDS Security on loopback with material made by tools/dds_security.sh in a temporary directory:
// the cell's CA, identities daemon/operator/observer and their signed permissions; a second run
// of the script is another cell whose participants the first does not trust. Every "nothing
// arrives" check runs next to a positive control in the same domain (the operator's samples do
// arrive), so it cannot pass because the network is simply down.
#include <gtest/gtest.h>

#include <cstdlib>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

namespace rhp::hal::dds {
namespace {

using std::chrono::milliseconds;
using testing::take_at_least;
using testing::wait_until;

class DdsSecurity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ =
        new std::string(::testing::TempDir() + "rhp_dds_security_" + std::to_string(::getpid()));
    for (const char* cell : {"/cell", "/other"}) {
      const std::string command = std::string(RHP_SOURCE_DIR) + "/tools/dds_security.sh '" +
                                  *root_ + cell + "' > /dev/null";
      ASSERT_EQ(std::system(command.c_str()), 0) << command;
    }
  }
  static void TearDownTestSuite() {
    (void)std::system(("rm -rf '" + *root_ + "'").c_str());
    delete root_;
  }

  /// Settings of identity `who` of cell directory `cell` ("cell" or "other") on `domain_id`.
  static DdsSettings secure(const std::string& cell, const std::string& who, int domain_id) {
    DdsSettings settings = load_dds_settings(*root_ + "/" + cell + "/" + who + ".yaml");
    settings.domain_id = domain_id;
    return settings;
  }

  static scene::SceneState one_object_scene() {
    scene::SceneState scene;
    scene::SceneObject target;
    target.size_x = target.size_y = target.height = 0.05;
    target.x = 0.1;
    target.is_target = true;
    scene.objects.push_back(target);
    return scene;
  }

  /// Writes `command` every 20 ms for `duration` (reliable delivery needs a matched reader; a
  /// sender that never matches keeps trying until the end).
  static void keep_sending(Publication<CommandSample>& sender, CommandSample command,
                           milliseconds duration) {
    const auto end = std::chrono::steady_clock::now() + duration;
    while (std::chrono::steady_clock::now() < end) {
      (void)sender.publish(command);
      ++command.command_id;
      std::this_thread::sleep_for(milliseconds(20));
    }
  }

  static std::string* root_;
};
std::string* DdsSecurity::root_ = nullptr;

TEST_F(DdsSecurity, OperatorSeesTheSceneAndSteers) {
  CellBridge daemon(secure("cell", "daemon", 191));
  ASSERT_TRUE(daemon.publish_scene(5, one_object_scene()).ok());
  Participant operator_side(secure("cell", "operator", 191));
  Subscription<SceneSample> scenes(operator_side);
  Publication<CommandSample> commands(operator_side);
  const auto got = take_at_least(scenes, 1, milliseconds(5000));
  ASSERT_EQ(got.size(), 1U) << "the authenticated operator got no scene";
  EXPECT_EQ(got[0].stamp_ns, 5);
  ASSERT_TRUE(wait_until([&] { return commands.writer().matched_readers() == 1; }));
  ASSERT_TRUE(commands.publish({"cell-1", "operator", 1, 0, CommandKind::kStop, 0, 0, 0}).ok());
  std::vector<ReceivedCommand> received;
  ASSERT_TRUE(wait_until([&] {
    for (auto& c : daemon.take_commands()) received.push_back(std::move(c));
    return !received.empty();
  }));
  EXPECT_TRUE(received[0].accepted) << received[0].rejection;
  EXPECT_EQ(received[0].command.issuer, "operator");
  // Only the daemon publishes the scene: the operator cannot forge one.
  EXPECT_THROW(Publication<SceneSample> forged(operator_side), DdsError);
}

TEST_F(DdsSecurity, ObserverReadsButCannotCreateACommandWriter) {
  CellBridge daemon(secure("cell", "daemon", 192));
  ASSERT_TRUE(daemon.publish_scene(6, one_object_scene()).ok());
  Participant observer(secure("cell", "observer", 192));
  Subscription<SceneSample> scenes(observer);
  EXPECT_EQ(take_at_least(scenes, 1, milliseconds(5000)).size(), 1U);
  try {
    Publication<CommandSample> commands(observer);
    FAIL() << "the observer's permissions allowed a Command writer";
  } catch (const DdsError& e) {
    EXPECT_EQ(e.code(), DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) << e.what();
    EXPECT_NE(std::string(e.what()).find("dds_create_writer"), std::string::npos) << e.what();
  }
}

TEST_F(DdsSecurity, ParticipantOfAnotherCaGetsNothingAndCannotSteer) {
  CellBridge daemon(secure("cell", "daemon", 193));
  ASSERT_TRUE(daemon.publish_scene(7, one_object_scene()).ok());
  // Fully configured, but its identity and permissions come from another CA.
  Participant rogue(secure("other", "operator", 193));
  Subscription<SceneSample> rogue_scenes(rogue);
  Publication<CommandSample> rogue_commands(rogue);
  // Positive control: the cell's own operator, same domain, same time.
  Participant operator_side(secure("cell", "operator", 193));
  Subscription<SceneSample> operator_scenes(operator_side);
  ASSERT_EQ(take_at_least(operator_scenes, 1, milliseconds(5000)).size(), 1U);

  keep_sending(rogue_commands, {"cell-1", "rogue", 1, 0, CommandKind::kStop, 0, 0, 0},
               milliseconds(1500));
  EXPECT_TRUE(daemon.take_commands().empty()) << "a command of another CA reached the daemon";
  EXPECT_TRUE(rogue_scenes.take().samples.empty()) << "a scene reached another CA's reader";
  EXPECT_EQ(rogue_scenes.reader().matched_writers(), 0U);
  EXPECT_EQ(daemon.matched_readers(TopicKind::kScene), 1U) << "only the operator's reader";
}

TEST_F(DdsSecurity, ParticipantWithoutSecurityGetsNothingAndCannotSteer) {
  CellBridge daemon(secure("cell", "daemon", 194));
  ASSERT_TRUE(daemon.publish_scene(8, one_object_scene()).ok());
  Participant plain(testing::loopback_settings(194));
  Subscription<SceneSample> plain_scenes(plain);
  Publication<CommandSample> plain_commands(plain);
  Participant operator_side(secure("cell", "operator", 194));
  Subscription<SceneSample> operator_scenes(operator_side);
  ASSERT_EQ(take_at_least(operator_scenes, 1, milliseconds(5000)).size(), 1U);

  keep_sending(plain_commands, {"cell-1", "plain", 1, 0, CommandKind::kStop, 0, 0, 0},
               milliseconds(1500));
  EXPECT_TRUE(daemon.take_commands().empty()) << "an unauthenticated command reached the daemon";
  EXPECT_TRUE(plain_scenes.take().samples.empty()) << "a scene reached an unauthenticated reader";
  EXPECT_EQ(plain_commands.writer().matched_readers(), 0U);
}

}  // namespace
}  // namespace rhp::hal::dds
