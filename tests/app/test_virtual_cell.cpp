// The virtual cell's world and its scene service: a CellWorld whose tool follows a joint reader
// (the arm's kinematics), lay-out rules, observations with noise against the exact world, the
// scene JSON a scene source sends, and the service's replies to good and bad requests.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "rhp/app/cell_world.h"
#include "rhp/app/virtual_cell.h"
#include "rhp/config/reader.h"
#include "rhp/sim/scene_json.h"

namespace rhp::app {
namespace {

const std::string kShippedCell = config::default_config_dir() + "/cell.yaml";

/// Joints a test sets; the world's thread reads them.
struct TestJoints {
  std::mutex mutex;
  hal::arm::JointVector q{};
  bool known = true;
  CellWorld::JointReader reader() {
    return [this](hal::arm::JointVector& out) {
      std::lock_guard<std::mutex> lock(mutex);
      out = q;
      return known;
    };
  }
  void set(const hal::arm::JointVector& v) {
    std::lock_guard<std::mutex> lock(mutex);
    q = v;
  }
};

/// Joints that put the tool at `pose` (table frame), the jaw at `opening`.
hal::arm::JointVector joints_at(const CellWorldOptions& o, const scene::PlanarPose& pose,
                                double opening, const hal::arm::JointVector& reference) {
  hal::arm::IkResult ik = o.arm.inverse(o.table.to_cell(pose), reference);
  EXPECT_EQ(ik.status, hal::arm::IkStatus::kOk) << pose.x << " " << pose.y << " " << pose.yaw;
  ik.q[hal::arm::index(hal::arm::Joint::kGripper)] = opening;
  return ik.q;
}

TEST(CellWorld, JawCommandFollowsTheGripperOpening) {
  EXPECT_EQ(jaw_from_opening(0.08, 0.08, 0.0), scene::JawCommand::kOpen);
  EXPECT_EQ(jaw_from_opening(0.041, 0.08, 0.0), scene::JawCommand::kOpen);
  EXPECT_EQ(jaw_from_opening(0.039, 0.08, 0.0), scene::JawCommand::kClose);
  EXPECT_EQ(jaw_from_opening(0.0, 0.08, 0.0), scene::JawCommand::kClose);
}

TEST(CellWorld, LaysOutOnlyWithTheToolAtTheStartPoseThenFollowsTheJoints) {
  const CellWorldOptions o = cell_world_options(kShippedCell, 5);
  TestJoints joints;
  hal::arm::JointVector reference{};
  reference[hal::arm::index(hal::arm::Joint::kWrist)] = -3.1;
  CellWorld world(o, joints.reader());
  const sim::Task task = world.prepare(0);
  ASSERT_FALSE(task.objects.empty());
  scene::SceneState scene;
  EXPECT_FALSE(world.observe(scene)) << "nothing laid out yet";
  // The tool 5 cm from the start pose: refused, naming the distance.
  const scene::PlanarPose start{task.gripper_x, task.gripper_y, task.gripper_yaw};
  joints.set(joints_at(o, {start.x + 0.05, start.y, start.yaw}, o.jaw_open_m, reference));
  try {
    world.lay_out();
    ADD_FAILURE() << "laid out with the tool away from the start pose";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("0.05"), std::string::npos) << e.what();
  }
  const hal::arm::JointVector at_start = joints_at(o, start, o.jaw_open_m, reference);
  joints.set(at_start);
  world.lay_out();
  ASSERT_TRUE(world.truth(scene));
  ASSERT_EQ(scene.objects.size(), task.objects.size());
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    EXPECT_EQ(scene.objects[i].id, static_cast<std::int32_t>(i));
    EXPECT_NEAR(scene.objects[i].x, task.objects[i].x, 1e-9) << "laid out where the task says";
  }
  // Observations carry noise: two differ from each other and from the truth, by millimetres.
  scene::SceneState a, b;
  ASSERT_TRUE(world.observe(a));
  ASSERT_TRUE(world.observe(b));
  EXPECT_NE(a.objects[0].x, b.objects[0].x);
  EXPECT_NEAR(a.objects[0].x, scene.objects[0].x, 0.02);

  // The world's tool follows the joints: move the arm 6 cm along the table's +x over 0.6 s.
  world.start();
  for (int k = 1; k <= 30; ++k) {
    joints.set(joints_at(o, {start.x + 0.002 * k, start.y, start.yaw}, o.jaw_open_m, at_start));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  world.stop();
  ASSERT_TRUE(world.truth(scene));
  EXPECT_NEAR(scene.gripper.x, start.x + 0.06, 0.005);
  EXPECT_NEAR(scene.gripper.y, start.y, 0.005);
  EXPECT_GT(world.stats().steps, 30U);
  world.clear();
  EXPECT_FALSE(world.truth(scene));
}

TEST(CellWorld, NoJointsNoLayOut) {
  const CellWorldOptions o = cell_world_options(kShippedCell, 5);
  TestJoints joints;
  joints.known = false;
  CellWorld world(o, joints.reader());
  (void)world.prepare(1);
  EXPECT_THROW(world.lay_out(), std::runtime_error);
}

TEST(SceneJson, RoundTripsExactlyAndRefusesBadFields) {
  const CellWorldOptions o = cell_world_options(kShippedCell, 3);
  TestJoints joints;
  CellWorld world(o, joints.reader());
  const sim::Task task = world.prepare(2);
  hal::arm::JointVector reference{};
  reference[hal::arm::index(hal::arm::Joint::kWrist)] = -3.1;
  joints.set(
      joints_at(o, {task.gripper_x, task.gripper_y, task.gripper_yaw}, o.jaw_open_m, reference));
  world.lay_out();
  scene::SceneState scene;
  ASSERT_TRUE(world.observe(scene));
  const nlohmann::json j = scene;
  const auto back = nlohmann::json::parse(j.dump()).get<scene::SceneState>();
  ASSERT_EQ(back.objects.size(), scene.objects.size());
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    EXPECT_EQ(back.objects[i].x, scene.objects[i].x);  // bit for bit through text
    EXPECT_EQ(back.objects[i].yaw, scene.objects[i].yaw);
    EXPECT_EQ(back.objects[i].id, scene.objects[i].id);
    EXPECT_EQ(back.objects[i].shape, scene.objects[i].shape);
  }
  EXPECT_EQ(back.gripper.x, scene.gripper.x);
  EXPECT_EQ(back.region_radius, scene.region_radius);

  auto refused = [&](const std::function<void(nlohmann::json&)>& edit) -> std::string {
    nlohmann::json bad = j;
    edit(bad);
    try {
      (void)bad.get<scene::SceneState>();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(refused([](nlohmann::json& b) { b["objects"][0].erase("yaw"); }).find("'yaw'"),
            std::string::npos);
  EXPECT_NE(
      refused([](nlohmann::json& b) { b["objects"][1]["size_x"] = -0.1; }).find("scene object 1"),
      std::string::npos);
  EXPECT_NE(refused([](nlohmann::json& b) { b["objects"][0]["shape"] = "sphere"; }).find("sphere"),
            std::string::npos);
  EXPECT_NE(refused([](nlohmann::json& b) { b["gripper"]["grasped"] = 99; }).find("grasped"),
            std::string::npos);
  EXPECT_NE(refused([](nlohmann::json& b) { b["region"]["x"] = "left"; }).find("wrong type"),
            std::string::npos);
}

TEST(VirtualCellService, AnswersEveryRequestAndNamesWhatIsWrong) {
  const CellWorldOptions o = cell_world_options(kShippedCell, 9);
  TestJoints joints;
  CellWorld world(o, joints.reader());
  auto ask = [&](const nlohmann::json& r) { return handle_virtual_cell_request(world, r); };
  EXPECT_FALSE(ask({{"command", "scene"}})["ok"].get<bool>());
  EXPECT_NE(ask({{"command", "scene"}})["error"].get<std::string>().find("clear"),
            std::string::npos);
  EXPECT_FALSE(ask({{"command", "prepare"}})["ok"].get<bool>());
  EXPECT_FALSE(ask({{"command", "prepare"}, {"index", -1}})["ok"].get<bool>());
  EXPECT_FALSE(ask({{"command", "prepare"}, {"index", 0}, {"region", "middle"}})["ok"].get<bool>());
  EXPECT_NE(ask({{"command", "fly"}})["error"].get<std::string>().find("unknown command 'fly'"),
            std::string::npos);
  EXPECT_FALSE(ask({{"nothing", 1}})["ok"].get<bool>());
  const nlohmann::json prepared =
      ask({{"command", "prepare"}, {"index", 4}, {"region", {{"x", 0.1}, {"y", -0.1}}}});
  ASSERT_TRUE(prepared["ok"].get<bool>()) << prepared.dump();
  const auto task = prepared["task"].get<sim::Task>();
  EXPECT_DOUBLE_EQ(task.region_x, 0.1);
  EXPECT_DOUBLE_EQ(task.region_y, -0.1);
  EXPECT_FALSE(ask({{"command", "lay-out"}})["ok"].get<bool>()) << "the tool is not at the start";
  hal::arm::JointVector reference{};
  reference[hal::arm::index(hal::arm::Joint::kWrist)] = -3.1;
  joints.set(
      joints_at(o, {task.gripper_x, task.gripper_y, task.gripper_yaw}, o.jaw_open_m, reference));
  ASSERT_TRUE(ask({{"command", "lay-out"}})["ok"].get<bool>());
  const nlohmann::json observed = ask({{"command", "scene"}});
  ASSERT_TRUE(observed["ok"].get<bool>());
  EXPECT_EQ(observed["scene"]["objects"].size(), task.objects.size());
  EXPECT_FALSE(observed["scene"]["objects"][0].contains("mass_kg")) << "no masses observed";
  const nlohmann::json truth = ask({{"command", "truth"}});
  ASSERT_TRUE(truth["ok"].get<bool>());
  EXPECT_TRUE(truth.contains("at_rest"));
  EXPECT_TRUE(ask({{"command", "status"}})["laid_out"].get<bool>());
  ASSERT_TRUE(ask({{"command", "clear"}})["ok"].get<bool>());
  EXPECT_FALSE(ask({{"command", "status"}})["laid_out"].get<bool>());
}

}  // namespace
}  // namespace rhp::app
