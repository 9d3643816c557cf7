// Unit tests of hal/dds without a network: IDL conversion, the dds: settings and their Cyclone
// XML, command validation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include "rhp/config/reader.h"
#include "rhp/hal/dds/cell_bridge.h"
#include "rhp/hal/dds/conversion.h"
#include "rhp/hal/dds/dds_config.h"

namespace rhp::hal::dds {
namespace {

scene::SceneState sample_scene(double shift) {
  scene::SceneState scene;
  scene.table_size_x = 0.61 + shift;
  scene.table_size_y = 0.59;
  scene.region_x = -0.123456789012345;
  scene.region_y = 0.1 + shift;
  scene.region_radius = 0.0625;
  scene::SceneObject box;
  box.shape = scene::ShapeKind::kBox;
  box.size_x = 0.04;
  box.size_y = 0.06;
  box.height = 0.05;
  box.x = 0.01 + shift;
  box.y = -0.2;
  box.z = 0.025;
  box.yaw = -3.0;
  box.is_target = true;
  box.id = 7;
  scene::SceneObject cylinder;
  cylinder.shape = scene::ShapeKind::kCylinder;
  cylinder.size_x = cylinder.size_y = 0.03;
  cylinder.height = 0.08;
  cylinder.x = std::nextafter(0.2, 1.0);
  cylinder.y = 1e-300;
  cylinder.z = 0.04;
  cylinder.yaw = 0.5;
  cylinder.dropped = true;
  cylinder.id = -1;
  scene.objects = {box, cylinder};
  scene.gripper.x = 0.11;
  scene.gripper.y = -0.12;
  scene.gripper.yaw = 1.25;
  scene.gripper.jaw_gap = 0.035;
  scene.gripper.jaw_closed = true;
  scene.gripper.grasped = 1;
  scene.finger_length = 0.021;
  scene.finger_width = 0.013;
  scene.jaw_open_gap = 0.079;
  return scene;
}

void expect_same_scene(const scene::SceneState& a, const scene::SceneState& b) {
  EXPECT_EQ(a.table_size_x, b.table_size_x);
  EXPECT_EQ(a.table_size_y, b.table_size_y);
  EXPECT_EQ(a.region_x, b.region_x);
  EXPECT_EQ(a.region_y, b.region_y);
  EXPECT_EQ(a.region_radius, b.region_radius);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    const auto& x = a.objects[i];
    const auto& y = b.objects[i];
    EXPECT_EQ(x.shape, y.shape);
    EXPECT_EQ(x.size_x, y.size_x);
    EXPECT_EQ(x.size_y, y.size_y);
    EXPECT_EQ(x.height, y.height);
    EXPECT_EQ(x.x, y.x);
    EXPECT_EQ(x.y, y.y);
    EXPECT_EQ(x.z, y.z);
    EXPECT_EQ(x.yaw, y.yaw);
    EXPECT_EQ(x.is_target, y.is_target);
    EXPECT_EQ(x.dropped, y.dropped);
    EXPECT_EQ(x.id, y.id);
  }
  EXPECT_EQ(a.gripper.x, b.gripper.x);
  EXPECT_EQ(a.gripper.y, b.gripper.y);
  EXPECT_EQ(a.gripper.yaw, b.gripper.yaw);
  EXPECT_EQ(a.gripper.jaw_gap, b.gripper.jaw_gap);
  EXPECT_EQ(a.gripper.jaw_closed, b.gripper.jaw_closed);
  EXPECT_EQ(a.gripper.grasped, b.gripper.grasped);
  EXPECT_EQ(a.finger_length, b.finger_length);
  EXPECT_EQ(a.finger_width, b.finger_width);
  EXPECT_EQ(a.jaw_open_gap, b.jaw_open_gap);
}

TEST(DdsConversion, SceneRoundTripIsLossless) {
  SceneSample in;
  in.cell_id = "cell-7";
  in.stamp_ns = 9'123'456'789'012'345;
  in.sequence = 42;
  in.scene = sample_scene(0.0);
  WireScene wire;
  to_wire(in, wire);
  EXPECT_EQ(wire.sample.scene.objects._length, 2U);
  const SceneSample out = from_wire(wire.sample);
  EXPECT_EQ(out.cell_id, in.cell_id);
  EXPECT_EQ(out.stamp_ns, in.stamp_ns);
  EXPECT_EQ(out.sequence, in.sequence);
  expect_same_scene(out.scene, in.scene);
}

TEST(DdsConversion, EmptySceneRoundTrip) {
  SceneSample in;
  in.cell_id = "c";
  WireScene wire;
  to_wire(in, wire);
  const SceneSample out = from_wire(wire.sample);
  EXPECT_TRUE(out.scene.objects.empty());
  expect_same_scene(out.scene, in.scene);
}

TEST(DdsConversion, DecisionRoundTripKeepsHorizon) {
  DecisionSample in;
  in.cell_id = "cell-1";
  in.stamp_ns = -5;
  in.sequence = 3;
  in.request_id = 77;
  in.action = {0.03, -0.015, 0.393, scene::JawCommand::kClose};
  in.score = -1.5e-3;
  in.rollouts = 32;
  in.predicted = {sample_scene(0.0), sample_scene(0.01), sample_scene(0.02)};
  in.predicted[2].objects.pop_back();
  WireDecision wire;
  to_wire(in, wire);
  const DecisionSample out = from_wire(wire.sample);
  EXPECT_EQ(out.request_id, 77U);
  EXPECT_TRUE(out.action == in.action);
  EXPECT_EQ(out.score, in.score);
  EXPECT_EQ(out.rollouts, 32);
  ASSERT_EQ(out.predicted.size(), 3U);
  for (std::size_t i = 0; i < 3; ++i) expect_same_scene(out.predicted[i], in.predicted[i]);
}

TEST(DdsConversion, TelemetryCommandHealthRoundTrip) {
  TelemetrySample telemetry;
  telemetry.cell_id = "cell-1";
  telemetry.joints = {{"shoulder", 0.5, -0.25, 0.6, 0x0637, "operation enabled", false},
                      {"gripper", 0.08, 0.0, 0.0, 0x0218, "fault", true}};
  telemetry.loop = {1000, 2, 3, 3999.5, 4100.25, 4800.0, 801.0};
  WireTelemetry wire_telemetry;
  to_wire(telemetry, wire_telemetry);
  const TelemetrySample t = from_wire(wire_telemetry.sample);
  ASSERT_EQ(t.joints.size(), 2U);
  EXPECT_EQ(t.joints[1].name, "gripper");
  EXPECT_EQ(t.joints[1].drive_state, "fault");
  EXPECT_TRUE(t.joints[1].fault);
  EXPECT_EQ(t.joints[0].statusword, 0x0637);
  EXPECT_EQ(t.joints[0].velocity, -0.25);
  EXPECT_EQ(t.loop.missed_cycles, 3U);
  EXPECT_EQ(t.loop.period_p99_us, 4100.25);

  CommandSample command{"cell-1", "operator", 9, 123, CommandKind::kPause, 0.1, -0.1, 0.05};
  WireCommand wire_command;
  to_wire(command, wire_command);
  const CommandSample c = from_wire(wire_command.sample);
  EXPECT_EQ(c.issuer, "operator");
  EXPECT_EQ(c.command_id, 9U);
  EXPECT_EQ(c.kind, CommandKind::kPause);
  EXPECT_EQ(c.region_y, -0.1);

  HealthSample health{"cell-1", "control-loop", 5, 6, HealthLevel::kWarn, "2 overruns"};
  WireHealth wire_health;
  to_wire(health, wire_health);
  const HealthSample h = from_wire(wire_health.sample);
  EXPECT_EQ(h.component, "control-loop");
  EXPECT_EQ(h.level, HealthLevel::kWarn);
  EXPECT_EQ(h.detail, "2 overruns");
}

TEST(DdsConversion, OverlongStringsAreRefusedNamingTheField) {
  SceneSample scene;
  scene.cell_id = std::string(kMaxCellIdLength, 'a');
  WireScene wire;
  EXPECT_NO_THROW(to_wire(scene, wire));
  scene.cell_id.push_back('b');
  try {
    to_wire(scene, wire);
    FAIL() << "a 64-character cell id was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cell_id"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at most 63"), std::string::npos) << e.what();
  }
  HealthSample health{"c", "x", 0, 0, HealthLevel::kOk, std::string(kMaxTextLength + 1, 'd')};
  WireHealth wire_health;
  EXPECT_THROW(to_wire(health, wire_health), std::invalid_argument);
}

TEST(DdsConversion, UnknownEnumOnTheWireIsRefused) {
  WireCommand wire;
  to_wire(CommandSample{"c", "i", 1, 0, CommandKind::kStop, 0, 0, 0}, wire);
  wire.sample.kind = static_cast<rhp_dds_CommandKind>(7);
  try {
    (void)from_wire(wire.sample);
    FAIL() << "command kind 7 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("kind"), std::string::npos) << e.what();
  }
}

TEST(DdsCommandValidation, ReasonsNameTheProblem) {
  const CommandLimits limits;
  CommandSample ok{"cell-1", "op", 1, 0, CommandKind::kStart, 0.1, -0.2, 0.05};
  EXPECT_EQ(validate_command(ok, "cell-1", limits), "");
  CommandSample other_cell = ok;
  other_cell.cell_id = "cell-2";
  EXPECT_NE(validate_command(other_cell, "cell-1", limits).find("not this cell"),
            std::string::npos);
  CommandSample no_issuer = ok;
  no_issuer.issuer.clear();
  EXPECT_NE(validate_command(no_issuer, "cell-1", limits).find("issuer"), std::string::npos);
  CommandSample zero_id = ok;
  zero_id.command_id = 0;
  EXPECT_NE(validate_command(zero_id, "cell-1", limits).find("command_id"), std::string::npos);
  CommandSample far = ok;
  far.region_x = 0.31;
  EXPECT_NE(validate_command(far, "cell-1", limits).find("centre"), std::string::npos);
  CommandSample nan = ok;
  nan.region_y = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(validate_command(nan, "cell-1", limits).find("centre"), std::string::npos);
  CommandSample tiny = ok;
  tiny.region_radius = 0.001;
  EXPECT_NE(validate_command(tiny, "cell-1", limits).find("radius 0.001"), std::string::npos);
  CommandSample stop = ok;
  stop.kind = CommandKind::kStop;
  stop.region_x = std::numeric_limits<double>::infinity();
  EXPECT_EQ(validate_command(stop, "cell-1", limits), "") << "stop carries no region";
}

std::string data(const std::string& name) {
  return std::string(RHP_TEST_DATA_DIR) + "/" + name;
}

std::string load_error(const std::string& fixture) {
  try {
    (void)load_dds_settings(data(fixture));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(DdsSettings, DefaultsWithoutSection) {
  const DdsSettings settings =
      read_dds_settings(config::Reader::from_string("other: 1\n", "inline"));
  EXPECT_EQ(settings.domain_id, 0);
  EXPECT_EQ(settings.network_interface, "lo");
  EXPECT_FALSE(settings.security.has_value());
}

TEST(DdsSettings, GoodFixture) {
  const DdsSettings settings = load_dds_settings(data("good_dds.yaml"));
  EXPECT_EQ(settings.domain_id, 17);
  EXPECT_EQ(settings.cell_id, "bench-cell_2");
  ASSERT_EQ(settings.peers.size(), 2U);
  EXPECT_EQ(settings.peers[1], "localhost");
  const std::string xml = cyclone_xml(settings);
  EXPECT_NE(xml.find("<ExternalDomainId>17</ExternalDomainId>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<NetworkInterface name=\"lo\"/>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<Peer address=\"localhost\"/>"), std::string::npos) << xml;
  EXPECT_EQ(xml.find("<Security>"), std::string::npos) << xml;
}

TEST(DdsSettings, ShippedCellFileLoads) {
  const DdsSettings settings = load_dds_settings(config::default_config_dir() + "/cell.yaml");
  EXPECT_EQ(settings.network_interface, "lo");
  EXPECT_FALSE(settings.security.has_value());
}

TEST(DdsSettings, BadFixturesNameKeyValueAndRange) {
  const std::string domain = load_error("bad_domain_id.yaml");
  EXPECT_NE(domain.find("dds.domain_id"), std::string::npos) << domain;
  EXPECT_NE(domain.find("231"), std::string::npos) << domain;
  EXPECT_NE(domain.find("230"), std::string::npos) << domain;
  const std::string cell = load_error("bad_cell_id.yaml");
  EXPECT_NE(cell.find("dds.cell_id"), std::string::npos) << cell;
  EXPECT_NE(cell.find("'cell one'"), std::string::npos) << cell;
  const std::string unknown = load_error("bad_unknown_key.yaml");
  EXPECT_NE(unknown.find("domain"), std::string::npos) << unknown;
  const std::string peers = load_error("bad_peers.yaml");
  EXPECT_NE(peers.find("dds.peers"), std::string::npos) << peers;
  const std::string incomplete = load_error("bad_security_incomplete.yaml");
  EXPECT_NE(incomplete.find("dds.security.identity_certificate"), std::string::npos) << incomplete;
  EXPECT_NE(incomplete.find("required"), std::string::npos) << incomplete;
}

TEST(DdsSettings, MissingSecurityFileIsNamed) {
  const std::string missing = load_error("bad_security_missing_file.yaml");
  EXPECT_NE(missing.find("dds.security.identity_ca"), std::string::npos) << missing;
  EXPECT_NE(missing.find("file not found"), std::string::npos) << missing;
  EXPECT_NE(missing.find(data("no_such_identity_ca.pem")), std::string::npos) << missing;
}

TEST(DdsSettings, SecurityPathsResolveAgainstTheFileAndEnterTheXml) {
  const std::string dir = ::testing::TempDir() + "dds_settings_security";
  ASSERT_EQ(std::system(("mkdir -p '" + dir + "'").c_str()), 0);
  for (const char* name : {"ca.pem", "me.pem", "me_key.pem", "gov.p7s", "perm.p7s"}) {
    std::ofstream(dir + "/" + name) << "x\n";
  }
  std::ofstream(dir + "/cell.yaml") << "dds:\n  security:\n    identity_ca: ca.pem\n"
                                       "    identity_certificate: me.pem\n"
                                       "    private_key: me_key.pem\n"
                                       "    permissions_ca: "
                                    << dir
                                    << "/ca.pem\n    governance: gov.p7s\n"
                                       "    permissions: perm.p7s\n";
  const DdsSettings settings = load_dds_settings(dir + "/cell.yaml");
  ASSERT_TRUE(settings.security.has_value());
  EXPECT_EQ(settings.security->identity_ca, dir + "/ca.pem");
  EXPECT_EQ(settings.security->permissions_ca, dir + "/ca.pem");
  EXPECT_EQ(settings.security->permissions, dir + "/perm.p7s");
  const std::string xml = cyclone_xml(settings);
  EXPECT_NE(xml.find("<PrivateKey>file:" + dir + "/me_key.pem</PrivateKey>"), std::string::npos)
      << xml;
  EXPECT_NE(xml.find("<Governance>file:" + dir + "/gov.p7s</Governance>"), std::string::npos)
      << xml;
}

TEST(DdsTopics, NamesRoundTripAndUnknownIsListed) {
  for (const std::string& name : topic_names()) EXPECT_EQ(topic_name(topic_from_name(name)), name);
  try {
    (void)topic_from_name("Scene");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("SceneState"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rhp::hal::dds
