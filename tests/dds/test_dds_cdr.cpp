// A published sample as a recording keeps it (CellBridge's published observer, to_cdr) is the
// sample as it went on the wire: byte for byte what a reader of the topic receives (Cyclone's
// own serialized form, dds_takecdr), and laid out as XCDR version 1 little-endian with its
// encapsulation header and end padding, checked field by field for one Health sample.
#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

namespace rhp::hal::dds {
namespace {

using std::chrono::milliseconds;
using testing::loopback_settings;
using testing::wait_until;

constexpr int kCdrDomain = 203;

/// The next sample of `reader` as the serialized form Cyclone received; "" if none came.
std::string take_serialized(const RawReader& reader) {
  std::string out;
  (void)wait_until(
      [&] {
        ddsi_serdata* data = nullptr;
        dds_sample_info_t info;
        if (dds_takecdr(reader.handle(), &data, 1, &info, DDS_ANY_STATE) != 1) return false;
        const std::uint32_t size = ddsi_serdata_size(data);
        out.assign(size, '\0');
        ddsi_serdata_to_ser(data, 0, size, out.data());
        ddsi_serdata_unref(data);
        return true;
      },
      milliseconds(5000));
  return out;
}

std::string u32(std::uint32_t v) {
  std::string s(4, '\0');
  std::memcpy(s.data(), &v, 4);  // little-endian host (x86_64): the encoding's byte order
  return s;
}
std::string u64(std::uint64_t v) {
  std::string s(8, '\0');
  std::memcpy(s.data(), &v, 8);
  return s;
}
std::string cdr_string(const std::string& text) {  // length with the NUL, bytes, NUL
  return u32(static_cast<std::uint32_t>(text.size() + 1)) + text + std::string(1, '\0');
}

TEST(DdsCdr, ARecordedSampleIsTheSampleOnTheWire) {
  CellBridge bridge(loopback_settings(kCdrDomain, "cell-1"));
  std::vector<std::pair<TopicKind, std::string>> recorded;
  bridge.set_published_observer([&](TopicKind kind, std::int64_t, const std::string& cdr) {
    recorded.emplace_back(kind, cdr);
  });
  Participant monitor(loopback_settings(kCdrDomain));
  RawReader health_reader(monitor, TopicKind::kHealth);
  RawReader scene_reader(monitor, TopicKind::kScene);
  ASSERT_TRUE(wait_until(
      [&] { return health_reader.matched_writers() == 1 && scene_reader.matched_writers() == 1; }));

  ASSERT_TRUE(
      bridge.publish_health({"", "planner", 42, 0, HealthLevel::kWarn, "late by 3 ms"}).ok());
  const std::string wire_health = take_serialized(health_reader);
  scene::SceneState scene;
  scene::SceneObject box;
  box.id = 4;
  box.size_x = box.size_y = box.height = 0.04;
  box.x = 0.1;
  box.y = -0.05;
  box.yaw = 0.3;
  box.is_target = true;
  scene.objects = {box, box};
  scene.objects[1].id = 5;
  scene.objects[1].is_target = false;
  ASSERT_TRUE(bridge.publish_scene(123456789, scene).ok());
  const std::string wire_scene = take_serialized(scene_reader);

  ASSERT_EQ(recorded.size(), 2U);
  EXPECT_EQ(recorded[0].first, TopicKind::kHealth);
  EXPECT_EQ(recorded[1].first, TopicKind::kScene);
  ASSERT_FALSE(wire_health.empty()) << "the Health sample never arrived";
  EXPECT_EQ(recorded[0].second, wire_health) << "the recorded Health is not the wire's";
  ASSERT_FALSE(wire_scene.empty()) << "the SceneState sample never arrived";
  EXPECT_EQ(recorded[1].second, wire_scene) << "the recorded SceneState is not the wire's";

  // Health, by hand: CDR_LE header; key cell_id, component (strings, 4-aligned); stamp_ns,
  // sequence (8-byte, 8-aligned from the body's start in XCDR1); level (enum, 4 bytes); detail.
  std::string expected("\x00\x01\x00\x03", 4);  // 3 bytes of padding end the body
  std::string body = cdr_string("cell-1");      // 11 bytes
  body += std::string(1, '\0');                 // to 12
  body += cdr_string("planner");                // 12 bytes: to 24, 8-aligned already
  body += u64(42);                              // stamp_ns
  body += u64(1);                               // the bridge's first Health sequence
  body += u32(1);                               // HEALTH_WARN
  body += cdr_string("late by 3 ms");           // to 61
  body += std::string(3, '\0');                 // to 64, a multiple of 4
  expected += body;
  EXPECT_EQ(recorded[0].second, expected);
}

TEST(DdsCdr, TheIdlAndTypeNamesDescribeTheTopics) {
  const std::string idl = cell_idl();
  EXPECT_NE(idl.find("module rhp_dds"), std::string::npos);
  for (const TopicKind kind : {TopicKind::kScene, TopicKind::kDecision, TopicKind::kTelemetry,
                               TopicKind::kCommand, TopicKind::kHealth}) {
    const std::string type = idl_type_name(kind);
    ASSERT_EQ(type.rfind("rhp_dds::", 0), 0U) << type;
    EXPECT_NE(idl.find("struct " + type.substr(9) + " {"), std::string::npos) << type;
    EXPECT_EQ(type.substr(9), topic_name(kind)) << "the topic is named after its type";
  }
}

}  // namespace
}  // namespace rhp::hal::dds
