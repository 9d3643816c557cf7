// Model files: round trip, refusal of models that do not fit the running configuration, and of
// truncated, corrupt or inconsistent files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/model_file.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic {
namespace {

using sim::ActionSpaceKind;

class ModelFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("rhp_model_file_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  [[nodiscard]] std::string path(const std::string& name) const { return (dir_ / name).string(); }

  static Model continuous_model() {
    const auto space =
        sim::make_action_space(ActionSpaceKind::kContinuous, sim::SimConfig{}.actions);
    ModelInfo info = make_model_info(*space, ImageSpec{});
    info.training = {{"stage", "il"}, {"seed", "17"}, {"command", "rhp train il --tasks 10"}};
    info.normalisation.feature_mean.assign(12, 0.25);
    info.normalisation.feature_std.assign(12, 0.5);
    info.normalisation.value_scale = 0.75;
    return make_model(info, 42);
  }
  static ModelRequirements running(ActionSpaceKind kind, const sim::ActionSpaceConfig& actions = {},
                                   const ImageSpec& image = {}) {
    return requirements_for(*sim::make_action_space(kind, actions), image);
  }
  static std::string read(const std::string& file) {
    std::ifstream in(file, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  static void write(const std::string& file, const std::string& bytes) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << bytes;
  }
  /// Expects load_model(file) to throw ModelFileError whose message names the file and contains
  /// `reason`.
  static void expect_refused(const std::string& file, const std::string& reason) {
    try {
      (void)load_model(file);
      ADD_FAILURE() << "loaded " << file;
    } catch (const ModelFileError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(file), std::string::npos) << what;
      EXPECT_NE(what.find(reason), std::string::npos) << what;
    }
  }

  std::filesystem::path dir_;
};

TEST_F(ModelFileTest, RoundTripKeepsWeightsMetadataAndOutputs) {
  const Model model = continuous_model();
  const std::string file = path("model.rhpm");
  save_model(model, file);
  EXPECT_FALSE(std::filesystem::exists(file + ".partial"));
  const Model loaded = load_model(file, running(ActionSpaceKind::kContinuous));
  EXPECT_TRUE(loaded.info == model.info);
  EXPECT_EQ(loaded.info.training.at("command"), "rhp train il --tasks 10");
  EXPECT_FALSE(loaded.info.source_revision.empty());
  EXPECT_EQ(loaded.info.source_revision, source_revision());
  const auto original = model.net->named_parameters();
  const auto restored = loaded.net->named_parameters();
  ASSERT_EQ(original.size(), restored.size());
  for (const auto& item : original)
    EXPECT_TRUE(torch::equal(item.value(), restored[item.key()])) << item.key();

  // Same decisions from the file as from memory.
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kContinuous, config.actions);
  const sim::Task task = sim::TaskGenerator(config.task, config.world).generate(3, 0);
  sim::SceneState state;
  for (const sim::ObjectSpec& o : task.objects) {
    sim::SceneObject so;
    so.size_x = o.size_x;
    so.size_y = o.size_y;
    so.x = o.x;
    so.y = o.y;
    so.is_target = state.objects.empty();
    state.objects.push_back(so);
  }
  LearnedHeuristic from_memory(model);
  LearnedHeuristic from_file(file, running(ActionSpaceKind::kContinuous));
  sim::Rng a(8);
  sim::Rng b(8);
  std::vector<sim::HeuristicOutput> out_a;
  std::vector<sim::HeuristicOutput> out_b;
  from_memory.evaluate({&state}, *space, {&a}, out_a);
  from_file.evaluate({&state}, *space, {&b}, out_b);
  EXPECT_EQ(out_a[0].value, out_b[0].value);
  EXPECT_EQ(out_a[0].sample.raw, out_b[0].sample.raw);
  EXPECT_EQ(out_a[0].sample.log_prob, out_b[0].sample.log_prob);
}

TEST_F(ModelFileTest, MismatchedActionSpaceIsRefusedNamingKeyExpectedAndFound) {
  const std::string file = path("model.rhpm");
  save_model(continuous_model(), file);
  try {
    (void)load_model(file, running(ActionSpaceKind::kDiscrete));
    FAIL() << "a continuous model loaded for the discrete space";
  } catch (const ModelMismatchError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file), std::string::npos) << what;
    EXPECT_NE(what.find("action_space: expected discrete, found continuous"), std::string::npos)
        << what;
    const int primitives =
        sim::make_action_space(ActionSpaceKind::kDiscrete, sim::SimConfig{}.actions)
            ->primitive_count();
    EXPECT_NE(what.find("action_dim: expected " + std::to_string(primitives) + ", found 4"),
              std::string::npos)
        << what;
  }
}

TEST_F(ModelFileTest, MismatchedActionLimitsAndImageSpecAreRefused) {
  const std::string file = path("model.rhpm");
  save_model(continuous_model(), file);
  sim::ActionSpaceConfig narrow;
  narrow.continuous_max_translation = 0.1;
  ImageSpec small;
  small.size_px = 32;
  small.frame = ImageFrame::kTarget;
  try {
    (void)load_model(file, running(ActionSpaceKind::kContinuous, narrow, small));
    FAIL() << "a model for other limits and images loaded";
  } catch (const ModelMismatchError& e) {
    std::map<std::string, std::pair<std::string, std::string>> by_key;
    for (const ModelMismatch& m : e.mismatches()) by_key[m.key] = {m.expected, m.found};
    EXPECT_EQ(by_key["action_lower[0]"], std::make_pair(std::string("-0.1"), std::string("-0.15")));
    EXPECT_EQ(by_key["action_upper[1]"], std::make_pair(std::string("0.1"), std::string("0.15")));
    EXPECT_EQ(by_key["image.size_px"], std::make_pair(std::string("32"), std::string("64")));
    EXPECT_EQ(by_key["image.frame"], std::make_pair(std::string("target"), std::string("table")));
    EXPECT_EQ(by_key.count("action_space"), 0u) << "only what differs";
    EXPECT_EQ(by_key.count("image.view_size_m"), 0u);
  }
}

TEST_F(ModelFileTest, TruncatedFileIsRefusedNamingTheFile) {
  const std::string file = path("model.rhpm");
  save_model(continuous_model(), file);
  const std::string bytes = read(file);
  write(file, bytes.substr(0, bytes.size() / 2));
  expect_refused(file, "truncated");
  write(file, bytes.substr(0, 14));
  expect_refused(file, "truncated");
  write(file, bytes + "x");
  expect_refused(file, "1 unexpected bytes after the weights");
}

TEST_F(ModelFileTest, CorruptFileIsRefusedNamingTheFile) {
  const std::string file = path("model.rhpm");
  save_model(continuous_model(), file);
  std::string bytes = read(file);
  bytes[bytes.size() - 100] = static_cast<char>(bytes[bytes.size() - 100] ^ 0x01);
  write(file, bytes);
  expect_refused(file, "corrupt");
  write(file, "not a model at all\n");
  expect_refused(file, "not a model file");
  expect_refused(path("missing.rhpm"), "cannot be opened");
}

/// FNV-1a 64, as the file format defines its checksum (written out here independently).
std::string fnv1a64_hex(const std::string& bytes) {
  std::uint64_t h = 14695981039346656037ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

/// The file with its metadata replaced and the header recomputed: a well-formed file whose
/// contents disagree.
std::string with_metadata(const std::string& bytes, const nlohmann::json& metadata) {
  std::istringstream in(bytes);
  std::string magic;
  std::string header;
  std::getline(in, magic);
  std::getline(in, header);
  std::istringstream h(header);
  int version = 0;
  std::size_t metadata_bytes = 0;
  std::size_t weight_bytes = 0;
  h >> version >> metadata_bytes >> weight_bytes;
  const std::size_t body = magic.size() + 1 + header.size() + 1;
  const std::string weights = bytes.substr(body + metadata_bytes, weight_bytes);
  const std::string text = metadata.dump();
  return magic + "\n" + std::to_string(version) + " " + std::to_string(text.size()) + " " +
         std::to_string(weights.size()) + " " + fnv1a64_hex(text + weights) + "\n" + text + weights;
}

nlohmann::json metadata_of(const std::string& bytes) {
  std::istringstream in(bytes);
  std::string line;
  std::getline(in, line);
  std::getline(in, line);
  std::istringstream h(line);
  int version = 0;
  std::size_t metadata_bytes = 0;
  h >> version >> metadata_bytes;
  const std::size_t body = bytes.find('\n', bytes.find('\n') + 1) + 1;
  return nlohmann::json::parse(bytes.substr(body, metadata_bytes));
}

TEST_F(ModelFileTest, WellFormedButInconsistentFilesAreRefused) {
  const std::string file = path("model.rhpm");
  save_model(continuous_model(), file);
  const std::string bytes = read(file);
  // The checksum helper agrees with the writer: the unchanged metadata loads.
  write(file, with_metadata(bytes, metadata_of(bytes)));
  EXPECT_NO_THROW((void)load_model(file));

  nlohmann::json other_network = metadata_of(bytes);
  other_network["network"]["trunk_hidden"] = {128, 32};
  write(file, with_metadata(bytes, other_network));
  expect_refused(file,
                 "parameter 'fc1.weight' has shape [64x128], the metadata's network needs "
                 "[32x128]");

  nlohmann::json other_version = metadata_of(bytes);
  other_version["format_version"] = 2;
  write(file, with_metadata(bytes, other_version));
  expect_refused(file, "format_version 2");

  nlohmann::json missing = metadata_of(bytes);
  missing["image"].erase("frame");
  write(file, with_metadata(bytes, missing));
  expect_refused(file, "missing key 'image.frame'");
}

}  // namespace
}  // namespace rhp::heuristic
