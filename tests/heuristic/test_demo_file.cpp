#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "rhp/heuristic/demo_file.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {
namespace {

namespace fs = std::filesystem;

sim::SceneState sample_scene(double shift) {
  sim::SceneState s;
  s.region_x = -0.12 + shift;
  s.region_y = 0.07;
  s.region_radius = 0.05;
  for (int k = 0; k < 3; ++k) {
    sim::SceneObject o;
    o.shape = k == 1 ? sim::ShapeKind::kCylinder : sim::ShapeKind::kBox;
    o.size_x = 0.03 + 0.01 * k;
    o.size_y = k == 1 ? o.size_x : 0.05;
    o.height = 0.045;
    o.x = 0.1 * k - 0.05 + shift;
    o.y = -0.02 * k + 1.0 / 3.0;  // not exactly representable in few digits: bits must survive
    o.z = 0.0225;
    o.yaw = 0.3 * k + M_PI / 7.0;
    o.is_target = k == 0;
    o.dropped = k == 2;
    s.objects.push_back(o);
  }
  s.gripper.x = 0.2 + shift;
  s.gripper.y = -0.1;
  s.gripper.yaw = -2.5;
  s.gripper.jaw_gap = 0.031;
  s.gripper.jaw_closed = true;
  s.gripper.grasped = 1;
  return s;
}

Demonstration sample_demo(int index, int steps, bool discrete) {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  Demonstration d;
  d.task_seed = 42;
  d.task_index = index;
  d.solved = steps > 0;
  d.expansions = 123 + index;
  d.planning_s = 1.25 + index;
  d.task = generator.generate(42, index);
  for (int k = 0; k < steps; ++k) {
    DemoStep s;
    s.state = sample_scene(0.01 * k);
    s.action.dx = 0.013 * k;
    s.action.dy = -0.007;
    s.action.dyaw = 0.1;
    s.action.jaw = k == 1 ? sim::JawCommand::kClose : sim::JawCommand::kKeep;
    s.primitive = discrete ? k % 20 : -1;
    s.vector = {s.action.dx, s.action.dy, s.action.dyaw, k == 1 ? 1.0 : 0.0};
    s.reward = k + 1 == steps ? 0.99 : -0.01;
    d.steps.push_back(s);
  }
  fill_returns_to_go(d.steps, 0.95);
  d.final_state = sample_scene(0.5);
  return d;
}

void expect_same_scene(const sim::SceneState& a, const sim::SceneState& b) {
  EXPECT_EQ(a.table_size_x, b.table_size_x);
  EXPECT_EQ(a.region_x, b.region_x);
  EXPECT_EQ(a.region_radius, b.region_radius);
  EXPECT_EQ(a.finger_width, b.finger_width);
  EXPECT_EQ(a.jaw_open_gap, b.jaw_open_gap);
  EXPECT_EQ(a.gripper.x, b.gripper.x);
  EXPECT_EQ(a.gripper.yaw, b.gripper.yaw);
  EXPECT_EQ(a.gripper.jaw_gap, b.gripper.jaw_gap);
  EXPECT_EQ(a.gripper.jaw_closed, b.gripper.jaw_closed);
  EXPECT_EQ(a.gripper.grasped, b.gripper.grasped);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (std::size_t k = 0; k < a.objects.size(); ++k) {
    EXPECT_EQ(a.objects[k].shape, b.objects[k].shape);
    EXPECT_EQ(a.objects[k].size_x, b.objects[k].size_x);
    EXPECT_EQ(a.objects[k].size_y, b.objects[k].size_y);
    EXPECT_EQ(a.objects[k].x, b.objects[k].x);
    EXPECT_EQ(a.objects[k].y, b.objects[k].y);
    EXPECT_EQ(a.objects[k].z, b.objects[k].z);
    EXPECT_EQ(a.objects[k].yaw, b.objects[k].yaw);
    EXPECT_EQ(a.objects[k].is_target, b.objects[k].is_target);
    EXPECT_EQ(a.objects[k].dropped, b.objects[k].dropped);
  }
}

class DemoFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("rhp_demo_file_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    path_ = (dir_ / "demos.rhpdemo").string();
    info_.action_space = sim::ActionSpaceKind::kDiscrete;
    info_.primitive_count = 20;
    info_.discount = 0.95;
    demos_ = {sample_demo(0, 3, true), sample_demo(1, 0, true), sample_demo(2, 5, true)};
    write_demo_file(path_, info_, demos_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string bytes() const {
    std::ifstream in(path_, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  void overwrite(const std::string& content) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
  }
  /// The message of the DemoFileError that reading throws ("" if none).
  std::string read_error(const DemoFileInfo& expected) const {
    try {
      (void)read_demo_file(path_, expected);
    } catch (const DemoFileError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
  std::string path_;
  DemoFileInfo info_;
  std::vector<Demonstration> demos_;
};

TEST_F(DemoFileTest, RoundTripsEveryFieldBitForBit) {
  DemoFileInfo found;
  const std::vector<Demonstration> read = read_demo_file(path_, info_, &found);
  EXPECT_EQ(found.discount, 0.95);
  EXPECT_EQ(found.primitive_count, 20);
  ASSERT_EQ(read.size(), demos_.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    const Demonstration& a = demos_[i];
    const Demonstration& b = read[i];
    EXPECT_EQ(a.task_seed, b.task_seed);
    EXPECT_EQ(a.task_index, b.task_index);
    EXPECT_EQ(a.solved, b.solved);
    EXPECT_EQ(a.expansions, b.expansions);
    EXPECT_EQ(a.planning_s, b.planning_s);
    EXPECT_EQ(a.task, b.task);
    ASSERT_EQ(a.steps.size(), b.steps.size());
    for (std::size_t k = 0; k < a.steps.size(); ++k) {
      expect_same_scene(a.steps[k].state, b.steps[k].state);
      EXPECT_EQ(a.steps[k].action, b.steps[k].action);
      EXPECT_EQ(a.steps[k].primitive, b.steps[k].primitive);
      EXPECT_EQ(a.steps[k].vector, b.steps[k].vector);
      EXPECT_EQ(a.steps[k].reward, b.steps[k].reward);
      EXPECT_EQ(a.steps[k].return_to_go, b.steps[k].return_to_go);
    }
    expect_same_scene(a.final_state, b.final_state);
  }
  EXPECT_FALSE(fs::exists(path_ + ".part")) << "the temporary file is renamed into place";
  ASSERT_EQ(list_demo_files(dir_.string()).size(), 1U);
}

TEST_F(DemoFileTest, ATruncatedFileIsRefusedNamingTheFileAndTheRecord) {
  const std::string full = bytes();
  // Cut inside the last record's payload.
  overwrite(full.substr(0, full.size() - 10));
  std::string what = read_error(info_);
  EXPECT_NE(what.find(path_), std::string::npos) << what;
  EXPECT_NE(what.find("truncated"), std::string::npos) << what;
  EXPECT_NE(what.find("record 2"), std::string::npos) << what;
  EXPECT_NE(what.find("byte offset"), std::string::npos) << what;
  // Cut inside the file header.
  overwrite(full.substr(0, 20));
  what = read_error(info_);
  EXPECT_NE(what.find("truncated"), std::string::npos) << what;
}

TEST_F(DemoFileTest, AFlippedBitIsRefusedAsCorruptNamingTheRecordAndOffset) {
  std::string content = bytes();
  // A byte inside the first record's payload (the file header is 32 bytes, a record's 24).
  const std::size_t at = 32 + 24 + 40;
  content[at] = static_cast<char>(content[at] ^ 0x10);
  overwrite(content);
  const std::string what = read_error(info_);
  EXPECT_NE(what.find(path_), std::string::npos) << what;
  EXPECT_NE(what.find("corrupt"), std::string::npos) << what;
  EXPECT_NE(what.find("record 0 at byte offset 32"), std::string::npos) << what;
  EXPECT_NE(what.find("checksum"), std::string::npos) << what;
}

TEST_F(DemoFileTest, AnotherVersionIsRefused) {
  std::string content = bytes();
  content[8] = 7;  // version field, little-endian u32 after the 8-byte magic
  overwrite(content);
  const std::string what = read_error(info_);
  EXPECT_NE(what.find("format version 7"), std::string::npos) << what;
  EXPECT_NE(what.find(path_), std::string::npos) << what;
}

TEST_F(DemoFileTest, AnotherActionSpaceOrPrimitiveCountIsRefused) {
  DemoFileInfo continuous;
  continuous.action_space = sim::ActionSpaceKind::kContinuous;
  std::string what = read_error(continuous);
  EXPECT_NE(what.find("holds discrete demonstrations, expected continuous"), std::string::npos)
      << what;
  DemoFileInfo fewer = info_;
  fewer.primitive_count = 12;
  what = read_error(fewer);
  EXPECT_NE(what.find("20 primitives"), std::string::npos) << what;
}

TEST_F(DemoFileTest, AFileOfAnotherKindOrTrailingBytesIsRefused) {
  std::string content = bytes();
  overwrite(content + "xyz");
  EXPECT_NE(read_error(info_).find("3 unexpected bytes"), std::string::npos) << read_error(info_);
  content[0] = 'X';
  overwrite(content);
  EXPECT_NE(read_error(info_).find("wrong magic"), std::string::npos);
  fs::remove(path_);
  EXPECT_NE(read_error(info_).find("cannot be opened"), std::string::npos);
}

}  // namespace
}  // namespace rhp::heuristic
