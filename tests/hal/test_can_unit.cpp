// Unit tests of the CAN side: CANopen codec, SDO encode/decode and abort texts, CiA 402 state
// decoding (CiA 402 masks) and transitions, error-frame decoding, the can-utils log format and
// the CAN logger's stamps, and the cell configuration fixtures.
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <fstream>
#include <memory>

#include "rhp/hal/can/can_log.h"
#include "rhp/hal/can/frame.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/hal/canopen/codec.h"
#include "rhp/hal/virtual_arm/virtual_drive.h"

namespace {

using namespace rhp::hal;
using namespace rhp::hal::canopen;
using can::CanFrame;

TEST(CanopenCodec, NmtSyncHeartbeatEmcy) {
  const CanFrame nmt = encode_nmt(NmtCommand::kResetCommunication, 3);
  EXPECT_EQ(nmt.id, 0x000U);
  ASSERT_EQ(nmt.len, 2);
  EXPECT_EQ(nmt.data[0], 0x82);
  EXPECT_EQ(nmt.data[1], 3);
  const auto req = decode_nmt(nmt);
  ASSERT_TRUE(req);
  EXPECT_EQ(req->command, NmtCommand::kResetCommunication);
  EXPECT_FALSE(decode_nmt(can::make_frame(0x000, {0x55, 1})));  // no such command

  EXPECT_EQ(encode_sync().id, 0x080U);
  EXPECT_EQ(encode_sync().len, 0);
  EXPECT_TRUE(is_sync(encode_sync()));

  const CanFrame hb = encode_heartbeat(5, NmtState::kOperational);
  EXPECT_EQ(hb.id, 0x705U);
  EXPECT_EQ(hb.data[0], 0x05);
  const auto hbd = decode_heartbeat(can::make_frame(0x77F, {0x7F}));
  ASSERT_TRUE(hbd);
  EXPECT_EQ(hbd->node, 127);
  EXPECT_EQ(hbd->state, NmtState::kPreOperational);
  EXPECT_FALSE(decode_heartbeat(can::make_frame(0x701, {0x33})));

  Emcy e;
  e.node = 2;
  e.error_code = 0x8611;
  e.error_register = 0x21;
  const CanFrame ef = encode_emcy(e);
  EXPECT_EQ(ef.id, 0x082U);
  EXPECT_EQ(ef.data[0], 0x11);
  EXPECT_EQ(ef.data[1], 0x86);
  const auto ed = decode_emcy(ef);
  ASSERT_TRUE(ed);
  EXPECT_EQ(ed->error_code, 0x8611);
  EXPECT_EQ(ed->error_register, 0x21);
  EXPECT_STREQ(emcy_text(0x8611), "following error");
  EXPECT_STREQ(emcy_text(0x2310), "current");
  EXPECT_FALSE(decode_emcy(encode_sync()));  // 0x080 without node is SYNC, not EMCY
}

TEST(CanopenCodec, EmcyClassesFollowTheCia301Table) {
  struct Case {
    std::uint16_t code;
    std::uint8_t cls;
    const char* text;
  };
  const Case cases[] = {
      {0x0000, 0x00, "error reset / no error"},
      {0x00FF, 0x00, "error reset / no error"},
      {0x1000, 0x10, "generic error"},
      {0x2310, 0x20, "current"},
      {0x3210, 0x30, "voltage"},
      {0x4210, 0x40, "temperature"},
      {0x5530, 0x50, "device hardware"},
      {0x6100, 0x60, "device software"},
      {0x7300, 0x70, "additional modules"},
      {0x8400, 0x80, "monitoring"},
      {0x9000, 0x90, "external error"},
      {0xF001, 0xF0, "additional functions"},
      {0xFF01, 0xFF, "device specific"},
      {0xA000, 0xA0, "unknown error class"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(emcy_class(c.code), c.cls) << std::hex << c.code;
    EXPECT_STREQ(emcy_text(c.code), c.text) << std::hex << c.code;
  }
  EXPECT_STREQ(emcy_text(0x8130), "heartbeat / life guard error");
  EXPECT_STREQ(emcy_class_text(0xFF), "device specific");
}

TEST(CanopenCodec, EmcyPolicyWarningsDoNotStopErrorsDo) {
  // Class 0x00: an error is gone, whatever the register still shows.
  EXPECT_EQ(classify_emcy(0x0000, 0x00), EmcySeverity::kReset);
  EXPECT_EQ(classify_emcy(0x0000, 0x11), EmcySeverity::kReset);
  EXPECT_EQ(classify_emcy(0x0012, 0x00), EmcySeverity::kReset);
  // Error register bits 0-5 clear: the device has no error active -> warning, in every class.
  for (std::uint16_t code : {0x1000, 0x2310, 0x4210, 0x8130, 0xF001, 0xFF01}) {
    EXPECT_EQ(classify_emcy(code, 0x00), EmcySeverity::kWarning) << std::hex << code;
    EXPECT_EQ(classify_emcy(code, kErrRegManufacturer), EmcySeverity::kWarning) << code;
    EXPECT_EQ(classify_emcy(code, 0x40), EmcySeverity::kWarning) << code;  // reserved bit
  }
  // Any standard error bit -> error, with or without the generic bit.
  for (std::uint8_t reg :
       {kErrRegGeneric, kErrRegCurrent, kErrRegVoltage, kErrRegTemperature, kErrRegCommunication,
        kErrRegDeviceProfile, static_cast<std::uint8_t>(kErrRegGeneric | kErrRegManufacturer)}) {
    EXPECT_EQ(classify_emcy(0x4210, reg), EmcySeverity::kError) << int{reg};
    EXPECT_EQ(classify_emcy(0xFF01, reg), EmcySeverity::kError) << int{reg};
  }
  EXPECT_EQ(classify_emcy(kEmcyHeartbeatError, kErrRegGeneric | kErrRegCommunication),
            EmcySeverity::kError);
  EXPECT_STREQ(to_string(EmcySeverity::kWarning), "warning");
}

TEST(CanopenCodec, ConsumerHeartbeatEntryLayout) {
  // 0x1016:01: bits 16-23 node id, bits 0-15 time in ms.
  EXPECT_EQ(encode_consumer_heartbeat(0x7F, 100), 0x007F0064U);
  EXPECT_EQ(encode_consumer_heartbeat(1, 65535), 0x0001FFFFU);
}

TEST(CanopenCodec, SdoExpeditedCommandBytesPerDesign) {
  // Download 4/3/2/1 bytes -> 0x23/0x27/0x2B/0x2F; index little-endian; data in bytes 4..7.
  const CanFrame d4 = encode_sdo_download(4, 0x1017, 0, 0x11223344, 4);
  EXPECT_EQ(d4.id, 0x604U);
  EXPECT_EQ(d4.data[0], 0x23);
  EXPECT_EQ(d4.data[1], 0x17);
  EXPECT_EQ(d4.data[2], 0x10);
  EXPECT_EQ(d4.data[4], 0x44);
  EXPECT_EQ(d4.data[7], 0x11);
  EXPECT_EQ(encode_sdo_download(4, 0x1000, 0, 1, 3).data[0], 0x27);
  EXPECT_EQ(encode_sdo_download(4, 0x1017, 0, 20, 2).data[0], 0x2B);
  const CanFrame d1 = encode_sdo_download(4, 0x6060, 0, 0x1FF, 1);
  EXPECT_EQ(d1.data[0], 0x2F);
  EXPECT_EQ(d1.data[4], 0xFF);
  EXPECT_EQ(d1.data[5], 0x00);  // masked to one byte

  const auto req = decode_sdo(d1);
  ASSERT_TRUE(req);
  EXPECT_EQ(req->kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(req->index, 0x6060);
  EXPECT_EQ(req->size, 1);
  EXPECT_EQ(req->value, 0xFFU);

  const CanFrame up = encode_sdo_upload_request(7, 0x6064, 0);
  EXPECT_EQ(up.data[0], 0x40);
  EXPECT_EQ(decode_sdo(up)->kind, SdoKind::kUploadRequest);
  for (std::uint8_t size = 1; size <= 4; ++size) {
    const CanFrame r = encode_sdo_upload_reply(7, 0x6064, 0, 0xA1B2C3D4, size);
    EXPECT_EQ(r.id, 0x587U);
    EXPECT_EQ(r.data[0], 0x43 | ((4 - size) << 2));
    const auto m = decode_sdo(r);
    ASSERT_TRUE(m);
    EXPECT_EQ(m->kind, SdoKind::kUploadReply);
    EXPECT_EQ(m->size, size);
    EXPECT_EQ(m->value, size == 4 ? 0xA1B2C3D4U : (0xA1B2C3D4U & ((1U << (8 * size)) - 1)));
  }
  const CanFrame ok = encode_sdo_download_reply(7, 0x1017, 0);
  EXPECT_EQ(ok.data[0], 0x60);
  EXPECT_EQ(decode_sdo(ok)->kind, SdoKind::kDownloadReply);

  const CanFrame abort = encode_sdo_abort(7, 0x2000, 1, kAbortNoObject, false);
  EXPECT_EQ(abort.data[0], 0x80);
  const auto am = decode_sdo(abort);
  ASSERT_TRUE(am);
  EXPECT_EQ(am->kind, SdoKind::kAbort);
  EXPECT_EQ(am->abort_code, 0x06020000U);
  EXPECT_EQ(am->index, 0x2000);
  EXPECT_EQ(am->subindex, 1);

  CanFrame segmented = encode_sdo_download(7, 0x1008, 0, 0, 4);
  segmented.data[0] = 0x21;  // segmented download initiate
  EXPECT_EQ(decode_sdo(segmented)->kind, SdoKind::kUnsupported);
  EXPECT_FALSE(decode_sdo(can::make_frame(0x607, {0x40, 0, 0})));  // short frame
}

TEST(CanopenCodec, AbortCodesDecodeToText) {
  EXPECT_STREQ(sdo_abort_text(0x06020000), "object does not exist in the object dictionary");
  EXPECT_STREQ(sdo_abort_text(0x05040000), "SDO protocol timed out");
  EXPECT_STREQ(sdo_abort_text(0x06010002), "attempt to write a read only object");
  EXPECT_STREQ(sdo_abort_text(0x06090030), "invalid value for parameter");
  EXPECT_STREQ(sdo_abort_text(0x12345678), "unknown abort code");
}

TEST(CanopenCodec, PdoPayloadsAreLittleEndianSigned) {
  const CanFrame r = encode_rpdo1(2, RpdoCommand{0x000F, -1000});
  EXPECT_EQ(r.id, 0x202U);
  EXPECT_EQ(r.len, 6);
  EXPECT_EQ(r.data[0], 0x0F);
  EXPECT_EQ(r.data[2], 0x18);  // -1000 = 0xFFFFFC18
  EXPECT_EQ(r.data[5], 0xFF);
  EXPECT_EQ(decode_rpdo1(r)->target_counts, -1000);
  const CanFrame t = encode_tpdo1(2, TpdoFeedback{0x0637, 123456});
  EXPECT_EQ(t.id, 0x182U);
  EXPECT_EQ(decode_tpdo1(t)->statusword, 0x0637);
  EXPECT_EQ(decode_tpdo1(t)->position_counts, 123456);
  EXPECT_EQ(encode_tpdo2(2, -5).id, 0x282U);
  EXPECT_EQ(*decode_tpdo2(encode_tpdo2(2, -5)), -5);
}

TEST(Cia402, StatuswordDecodingUsesDesignMasks) {
  // Upper bits (voltage enabled 0x10, remote 0x200, warning 0x80, target reached 0x400) must not
  // change the decoded state; bit 5 only matters under mask 0x6F.
  const std::uint16_t noise = 0x0690;
  EXPECT_EQ(decode_statusword(0x0000), Cia402State::kNotReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0040 | noise), Cia402State::kSwitchOnDisabled);
  EXPECT_EQ(decode_statusword(0x0060), Cia402State::kSwitchOnDisabled);  // bit 5 ignored (0x4F)
  EXPECT_EQ(decode_statusword(0x0021 | noise), Cia402State::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0023 | noise), Cia402State::kSwitchedOn);
  EXPECT_EQ(decode_statusword(0x0027 | noise), Cia402State::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0007 | noise), Cia402State::kQuickStopActive);
  EXPECT_EQ(decode_statusword(0x000F | noise), Cia402State::kFaultReactionActive);
  EXPECT_EQ(decode_statusword(0x0008 | noise), Cia402State::kFault);
  EXPECT_EQ(decode_statusword(0x0028), Cia402State::kFault);
  EXPECT_EQ(decode_statusword(0x0001), Cia402State::kUnknown);
  for (Cia402State s :
       {Cia402State::kSwitchOnDisabled, Cia402State::kReadyToSwitchOn, Cia402State::kSwitchedOn,
        Cia402State::kOperationEnabled, Cia402State::kQuickStopActive,
        Cia402State::kFaultReactionActive, Cia402State::kFault}) {
    EXPECT_EQ(decode_statusword(encode_statusword(s, true)), s) << to_string(s);
  }
}

TEST(Cia402, MasterAndDriveSideReachEachGoal) {
  // Drive the drive-side transition function with the master's controlword choice: each goal is
  // reached from switch on disabled in a bounded number of exchanges, via the standard commands.
  auto run = [](Cia402State s, DriveGoal goal, bool reset) {
    std::uint16_t cw = 0;
    for (int i = 0; i < 10; ++i) {
      const std::uint16_t next = next_controlword(s, goal, reset, cw);
      s = apply_controlword(s, next, cw, true);
      cw = next;
    }
    return s;
  };
  EXPECT_EQ(run(Cia402State::kSwitchOnDisabled, DriveGoal::kEnabled, false),
            Cia402State::kOperationEnabled);
  EXPECT_EQ(run(Cia402State::kOperationEnabled, DriveGoal::kQuickStop, false),
            Cia402State::kQuickStopActive);
  EXPECT_EQ(run(Cia402State::kOperationEnabled, DriveGoal::kDisabled, false),
            Cia402State::kSwitchOnDisabled);
  EXPECT_EQ(run(Cia402State::kQuickStopActive, DriveGoal::kEnabled, false),
            Cia402State::kOperationEnabled);
  EXPECT_EQ(run(Cia402State::kFault, DriveGoal::kEnabled, false),
            Cia402State::kFault);  // no reset asked
  EXPECT_EQ(run(Cia402State::kFault, DriveGoal::kDisabled, true), Cia402State::kSwitchOnDisabled);

  EXPECT_EQ(next_controlword(Cia402State::kSwitchOnDisabled, DriveGoal::kEnabled, false, 0),
            controlword::kShutdown);
  EXPECT_EQ(next_controlword(Cia402State::kReadyToSwitchOn, DriveGoal::kEnabled, false, 6),
            controlword::kSwitchOn);
  EXPECT_EQ(next_controlword(Cia402State::kSwitchedOn, DriveGoal::kEnabled, false, 7),
            controlword::kEnableOperation);
  EXPECT_EQ(next_controlword(Cia402State::kOperationEnabled, DriveGoal::kQuickStop, false, 15),
            controlword::kQuickStop);
  // Fault reset is an edge: 0x80 after 0x00, 0x00 after 0x80.
  EXPECT_EQ(next_controlword(Cia402State::kFault, DriveGoal::kDisabled, true, 0x00),
            controlword::kFaultReset);
  EXPECT_EQ(next_controlword(Cia402State::kFault, DriveGoal::kDisabled, true, 0x80), 0x00);
  // Drive side: holding bit 7 high does not reset twice; a fault not cleared stays.
  EXPECT_EQ(apply_controlword(Cia402State::kFault, 0x80, 0x80, true), Cia402State::kFault);
  EXPECT_EQ(apply_controlword(Cia402State::kFault, 0x80, 0x00, false), Cia402State::kFault);
  EXPECT_EQ(apply_controlword(Cia402State::kOperationEnabled, 0x02, 0x0F, true),
            Cia402State::kQuickStopActive);
  EXPECT_EQ(apply_controlword(Cia402State::kSwitchOnDisabled, 0x0F, 0x00, true),
            Cia402State::kSwitchOnDisabled);
  // Transition 16 (quick stop active -> operation enabled) exists for option codes 5-8 only.
  EXPECT_EQ(apply_controlword(Cia402State::kQuickStopActive, 0x0F, 0x02, true,
                              quick_stop_option::kRampAndHold),
            Cia402State::kOperationEnabled);
  EXPECT_EQ(apply_controlword(Cia402State::kQuickStopActive, 0x0F, 0x02, true,
                              quick_stop_option::kRampThenDisable),
            Cia402State::kQuickStopActive);
  EXPECT_EQ(apply_controlword(Cia402State::kQuickStopActive, 0x00, 0x02, true,
                              quick_stop_option::kRampThenDisable),
            Cia402State::kSwitchOnDisabled);
}

TEST(CanFrame, ErrorFramesDecodeBusOffPassiveOverflow) {
  CanFrame f;
  f.error = true;
  f.id = CAN_ERR_BUSOFF;
  EXPECT_TRUE(can::decode_error_frame(f).bus_off);
  EXPECT_EQ(can::describe(can::decode_error_frame(f)).rfind("bus-off", 0), 0U);
  f.id = CAN_ERR_CRTL;
  f.data[1] = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_RX_OVERFLOW;
  f.data[6] = 12;
  f.data[7] = 130;
  const can::CanErrorInfo info = can::decode_error_frame(f);
  EXPECT_FALSE(info.bus_off);
  EXPECT_TRUE(info.error_passive);
  EXPECT_TRUE(info.rx_overflow);
  EXPECT_EQ(info.rx_error_count, 130);
  EXPECT_NE(can::describe(info).find("rec 130"), std::string::npos);
  f.data[1] = CAN_ERR_CRTL_ACTIVE;
  EXPECT_TRUE(can::decode_error_frame(f).error_active);
  EXPECT_NE(can::describe(can::decode_error_frame(f)).find("error-active"), std::string::npos);
  f.id = CAN_ERR_RESTARTED;
  EXPECT_TRUE(can::decode_error_frame(f).restarted);
  f.error = false;
  EXPECT_FALSE(can::decode_error_frame(f).error_passive);  // a data frame is not an error frame
}

TEST(CanLog, FormatMatchesCanUtilsAndRoundTrips) {
  CanFrame f = can::make_frame(0x181, {1, 2, 3, 4, 5, 6, 7, 8});
  f.timestamp_ns = 1'700'000'000'123'456'789;
  EXPECT_EQ(can::format_log_line(f, "vcan0"), "(1700000000.123456) vcan0 181#0102030405060708");
  CanFrame sync = encode_sync();
  sync.timestamp_ns = 1'700'000'000'000'001'000;
  EXPECT_EQ(can::format_log_line(sync, "vcan0"), "(1700000000.000001) vcan0 080#");
  CanFrame ext = can::make_frame(0x12345, {0xAB});
  ext.extended = true;
  ext.timestamp_ns = 1'700'000'000'500'000'000;
  EXPECT_EQ(can::format_log_line(ext, "can0"), "(1700000000.500000) can0 00012345#AB");
  CanFrame err;
  err.error = true;
  err.id = CAN_ERR_BUSOFF;
  err.len = 8;
  err.timestamp_ns = ext.timestamp_ns;
  EXPECT_EQ(can::format_log_line(err, "can0").substr(20), "can0 20000040#0000000000000000");
  CanFrame rtr = can::make_frame(0x701, {});
  rtr.rtr = true;
  rtr.timestamp_ns = ext.timestamp_ns;
  EXPECT_EQ(can::format_log_line(rtr, "can0").substr(20), "can0 701#R");

  for (const CanFrame& in : {f, sync, ext, err, rtr}) {
    const std::string line = can::format_log_line(in, "vcan0");
    const can::CanLogEntry e = can::parse_log_line(line, 1);
    EXPECT_EQ(e.iface, "vcan0");
    EXPECT_EQ(e.frame.id, in.id) << line;
    EXPECT_EQ(e.frame.len, in.len) << line;
    EXPECT_EQ(e.frame.extended, in.extended) << line;
    EXPECT_EQ(e.frame.error, in.error) << line;
    EXPECT_EQ(e.frame.rtr, in.rtr) << line;
    EXPECT_EQ(e.frame.data, in.data) << line;
    EXPECT_EQ(e.timestamp_ns / 1000, in.timestamp_ns / 1000) << line;
    EXPECT_EQ(can::format_log_line(e.frame, e.iface), line);
  }
}

TEST(CanLog, MalformedLinesAreRefusedWithTheirLineNumber) {
  const char* bad[] = {
      "1700000000.000100 vcan0 080#",                      // no parentheses
      "(1700000000.0001) vcan0 080#",                      // 4 decimals
      "(1700000000.000100) vcan0 18G#01",                  // not hex
      "(1700000000.000100) vcan0 1810#01",                 // 4-digit id
      "(1700000000.000100) vcan0 181#010",                 // odd digits
      "(1700000000.000100) vcan0 181#010203040506070809",  // 9 bytes
      "(1700000000.000100) vcan0 181",                     // no '#'
      "(1700000000.000100) vcan0 181##0102",               // CAN FD
      "(1700000000.000100)  181#01",                       // missing interface
  };
  for (const char* line : bad) {
    try {
      (void)can::parse_log_line(line, 42, "x.log");
      ADD_FAILURE() << "accepted: " << line;
    } catch (const can::CanLogError& e) {
      EXPECT_EQ(e.line(), 42U);
      EXPECT_EQ(std::string(e.what()).rfind("x.log:42: ", 0), 0U) << e.what();
    }
  }
  try {
    (void)can::read_log_file(RHP_TEST_DATA_DIR "/bad.log");
    ADD_FAILURE() << "bad.log accepted";
  } catch (const can::CanLogError& e) {
    EXPECT_EQ(e.line(), 3U) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.log:3:"), std::string::npos) << e.what();
  }
}

TEST(CanLog, LoggerStampsOnItsClockShiftedByTheRecordedWallOffset) {
  const std::string path = testing::TempDir() + "/rhp_can_logger_test.log";
  rhp::lockfree::ManualClock clock(1'000 * rhp::lockfree::kNsPerSecond);
  std::int64_t offset = 0;
  {
    can::CanLogger logger(path, 5, clock);
    offset = logger.wall_offset_ns();
    can::CanLogger::Channel& a = logger.add_channel("loop:vcan0");
    can::CanLogger::Channel& b = logger.add_channel("vcan0");
    for (int i = 0; i < 100; ++i) {
      CanFrame f = can::make_frame(0x180 + (i % 5), {static_cast<std::uint8_t>(i)});
      f.timestamp_ns = 123;  // a transport's stamp: the log ignores it and stamps on its clock
      EXPECT_TRUE((i % 2 == 0 ? a : b).push(f));
      clock.advance(1'000'000);
    }
    logger.flush();
    EXPECT_EQ(logger.lines_written(), 100U);
    EXPECT_EQ(logger.dropped(), 0U);
  }
  const auto entries = can::read_log_file(path);
  ASSERT_EQ(entries.size(), 100U);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(entries[i].iface, "vcan0");  // "loop:" prefix stripped so the log replays on vcan0
    EXPECT_EQ(entries[i].frame.data[0], i);
    const std::int64_t expected =
        1'000 * rhp::lockfree::kNsPerSecond + static_cast<std::int64_t>(i) * 1'000'000 + offset;
    EXPECT_EQ(entries[i].timestamp_ns, expected / 1000 * 1000) << "line " << i + 1;
  }
  // The offset is recorded beside the log, once.
  std::ifstream time_file(path + ".time");
  ASSERT_TRUE(time_file.good());
  std::string line;
  std::string recorded;
  std::string clock_kind;
  while (std::getline(time_file, line)) {
    if (line.rfind("wall_minus_monotonic_ns: ", 0) == 0) recorded = line.substr(25);
    if (line.rfind("clock: ", 0) == 0) clock_kind = line.substr(7);
  }
  EXPECT_EQ(recorded, std::to_string(offset));
  EXPECT_EQ(clock_kind, "virtual");
}

// ---- configuration fixtures ----

std::string config_error(const std::string& file) {
  try {
    (void)load_can_config(std::string(RHP_TEST_DATA_DIR) + "/" + file);
  } catch (const rhp::config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CellConfig, GoodFixtureAndShippedCellParse) {
  const CanCellConfig c = load_can_config(RHP_TEST_DATA_DIR "/cell_good.yaml");
  EXPECT_EQ(c.interface, "vcan0");
  EXPECT_EQ(c.bitrate, 1'000'000);
  EXPECT_EQ(c.sync_period_ns(), 4'000'000);
  EXPECT_EQ(c.heartbeat_timeout_ms, 100);
  ASSERT_EQ(c.drives.size(), 5U);
  EXPECT_EQ(c.drives[3].name, "lift");
  EXPECT_EQ(c.drives[3].node_id, 4);
  EXPECT_EQ(c.drives[3].sim.initial_counts, 200000);
  EXPECT_EQ(c.drive_index(5), 4);
  EXPECT_EQ(c.drive_index(9), -1);
  EXPECT_EQ(c.master_node_id, 127);
  EXPECT_EQ(c.master_heartbeat_ms, 20);
  EXPECT_EQ(c.master_heartbeat_timeout_ms, 100);
  EXPECT_EQ(c.comm_loss_reaction, abort_connection_option::kQuickStop);
  EXPECT_EQ(c.quick_stop_option_code, quick_stop_option::kRampAndHold);
  EXPECT_EQ(c.mode_switch_timeout_ms, 500);
  EXPECT_EQ(c.drives[0].sim.mode_switch_ms, 12);  // default: the mode switch takes 3 cycles

  const CanCellConfig shipped = load_can_config(rhp::config::default_config_dir() + "/cell.yaml");
  ASSERT_EQ(shipped.drives.size(), 5U);
  const char* names[] = {"shoulder", "elbow", "wrist", "lift", "gripper"};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(shipped.drives[i].name, names[i]);
    EXPECT_EQ(shipped.drives[i].node_id, i + 1);
    EXPECT_NE(shipped.drives[i].node_id, shipped.master_node_id);
  }
  EXPECT_GE(shipped.master_heartbeat_timeout_ms,
            shipped.min_master_heartbeat_timeout_ms(shipped.sync_period_us));
}

TEST(CellConfig, BadFixturesAreRefusedWithKeyValueAndRange) {
  struct Case {
    const char* file;
    std::vector<const char*> needles;
  };
  const Case cases[] = {
      {"bad_unknown_key.yaml",
       {"bad_unknown_key.yaml:5", "can.heartbeat_period_ms", "unknown key"}},
      {"bad_duplicate_node.yaml", {"drives[1].node_id", "duplicate node id 1"}},
      {"bad_bitrate.yaml", {"can.bitrate", "800001", "125000, 250000, 500000, 1000000"}},
      {"bad_heartbeat_timeout.yaml",
       {"can.heartbeat_timeout_ms", "25", "1.5 x heartbeat_producer_ms (20)"}},
      {"bad_node_range.yaml", {"drives[0].node_id", "128", "[1, 127]"}},
      {"bad_no_drives.yaml", {"drives", "missing or empty"}},
      {"bad_sim_limits.yaml", {"drives[0].sim.max_counts", "greater than min_counts (1000)"}},
      {"bad_master_node_id.yaml",
       {"drives[1].node_id", "value 2", "master's own node id", "[1, 127] except 2"}},
      {"bad_master_heartbeat_timeout.yaml",
       {"can.master_heartbeat_timeout_ms", "value 35", "at least 40", "[40, 65535]",
        "master_heartbeat_ms (20)", "sync_period_us (10000 us)"}},
      {"bad_quick_stop_option.yaml", {"can.quick_stop_option_code", "value 5", "2 (", "6 ("}},
      {"bad_comm_loss_reaction.yaml", {"can.comm_loss_reaction", "'none'", "quick-stop", "fault"}},
      {"bad_mode_switch.yaml", {"drives[0].sim.mode_switch_ms", "9000", "[0, 5000]"}},
  };
  for (const Case& c : cases) {
    const std::string msg = config_error(c.file);
    ASSERT_FALSE(msg.empty()) << c.file << " was accepted";
    for (const char* needle : c.needles)
      EXPECT_NE(msg.find(needle), std::string::npos) << c.file << ": " << msg;
  }
}

// ---- the virtual drive's object dictionary and PDO mapping rules (no bus) ----

TEST(VirtualDrive, SdoServerValidatesMappingAndAccess) {
  DriveConfig cfg;
  cfg.name = "elbow";
  cfg.node_id = 2;
  virtual_arm::VirtualDrive drive(cfg, 0);
  std::vector<CanFrame> out;
  drive.power_on(0, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0].id, 0x702U);  // boot-up
  EXPECT_EQ(out[0].data[0], 0x00);
  auto sdo = [&](const CanFrame& request) {
    out.clear();
    drive.handle(request, 0, out);
    EXPECT_EQ(out.size(), 1U);
    return out.empty() ? SdoMessage{} : *decode_sdo(out[0]);
  };
  EXPECT_EQ(sdo(encode_sdo_upload_request(2, 0x1000, 0)).value & 0xFFFF, 402U);
  EXPECT_EQ(sdo(encode_sdo_upload_request(2, 0x2000, 0)).abort_code, kAbortNoObject);
  EXPECT_EQ(sdo(encode_sdo_upload_request(2, 0x1600, 9)).abort_code, kAbortNoSubindex);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x6041, 0, 0, 2)).abort_code, kAbortReadOnly);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1017, 0, 20, 4)).abort_code, kAbortLength);  // u16 object
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x6060, 0, 1, 1)).abort_code, kAbortValueRange);  // only CSP
  // Mapping of a valid PDO is refused; after invalidating, an unmappable object is refused.
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1600, 1, kMapControlword, 4)).abort_code,
            0U);  // 0x1400 invalid by default
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1600, 0, 1, 1)).kind, SdoKind::kDownloadReply);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1400, 1, kCobRpdo1 + 2, 4)).kind, SdoKind::kDownloadReply);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1600, 0, 0, 1)).abort_code, kAbortDeviceState);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1400, 1, kCobRpdo1 + 3, 4)).abort_code,
            kAbortValueRange);  // valid COB change
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1A00, 1, 0x10170010, 4)).abort_code, kAbortNotMappable);
  EXPECT_EQ(sdo(encode_sdo_download(2, 0x1600, 2, kMapStatusword, 4)).abort_code,
            kAbortDeviceState);
  // Stopped: no SDO answers at all.
  out.clear();
  drive.handle(encode_nmt(NmtCommand::kStop, 2), 0, out);
  drive.handle(encode_sdo_upload_request(2, 0x1000, 0), 0, out);
  EXPECT_TRUE(out.empty());
}

// ---- the virtual drive supervising the master (no bus: frames in, frames out) ----

class DriveBench {
 public:
  explicit DriveBench(std::int16_t reaction = abort_connection_option::kQuickStop,
                      std::int16_t qs_option = quick_stop_option::kRampAndHold) {
    cfg_.name = "wrist";
    cfg_.node_id = 3;
    cfg_.sim.initial_counts = 1000;
    drive_ = std::make_unique<virtual_arm::VirtualDrive>(cfg_, 0);
    drive_->power_on(0, out_);
    handle(encode_nmt(NmtCommand::kStart, 3));
    EXPECT_EQ(write(0x6007, 0, static_cast<std::uint16_t>(reaction), 2), 0U);
    EXPECT_EQ(write(0x605A, 0, static_cast<std::uint16_t>(qs_option), 2), 0U);
    EXPECT_EQ(write(0x1016, 1, encode_consumer_heartbeat(127, 50), 4), 0U);
    for (std::uint16_t cw : {0x06, 0x07, 0x0F}) EXPECT_EQ(write(0x6040, 0, cw, 2), 0U);
    EXPECT_EQ(drive_->state(), Cia402State::kOperationEnabled);
  }
  /// SDO download; returns the abort code (0 = accepted).
  std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                      std::uint8_t size) {
    handle(encode_sdo_download(3, index, sub, value, size));
    for (const CanFrame& f : out_) {
      const auto m = decode_sdo(f);
      if (m && m->kind == SdoKind::kAbort) return m->abort_code;
      if (m && m->kind == SdoKind::kDownloadReply) return 0;
    }
    return 0xFFFFFFFF;
  }
  std::uint32_t read(std::uint16_t index, std::uint8_t sub) {
    handle(encode_sdo_upload_request(3, index, sub));
    for (const CanFrame& f : out_) {
      const auto m = decode_sdo(f);
      if (m && m->kind == SdoKind::kUploadReply) return m->value;
    }
    return 0xFFFFFFFF;
  }
  void handle(const CanFrame& f, std::int64_t t_ns = -1) {
    out_.clear();
    drive_->handle(f, t_ns < 0 ? now_ : t_ns, out_);
  }
  void tick_at(std::int64_t t_ns) {
    now_ = t_ns;
    out_.clear();
    drive_->tick(t_ns, out_);
  }
  std::vector<Emcy> emcys() const {
    std::vector<Emcy> e;
    for (const CanFrame& f : out_)
      if (const auto m = decode_emcy(f)) e.push_back(*m);
    return e;
  }
  virtual_arm::VirtualDrive& drive() { return *drive_; }
  std::int64_t now_ = 0;

 private:
  DriveConfig cfg_;
  std::unique_ptr<virtual_arm::VirtualDrive> drive_;
  std::vector<CanFrame> out_;
};

constexpr std::int64_t kMs = 1'000'000;

TEST(VirtualDrive, AcceptsOnlyTheOptionCodesItImplements) {
  DriveBench b;
  for (std::int16_t v : {2, 6}) EXPECT_EQ(b.write(0x605A, 0, std::uint16_t(v), 2), 0U) << v;
  for (std::int16_t v : {0, 1, 3, 4, 5, 7, 8, -1})
    EXPECT_EQ(b.write(0x605A, 0, static_cast<std::uint16_t>(v), 2), kAbortValueRange) << v;
  for (std::int16_t v : {0, 1, 2, 3}) EXPECT_EQ(b.write(0x6007, 0, std::uint16_t(v), 2), 0U) << v;
  for (std::int16_t v : {4, -1})
    EXPECT_EQ(b.write(0x6007, 0, static_cast<std::uint16_t>(v), 2), kAbortValueRange) << v;
  EXPECT_EQ(b.read(0x1016, 0), 1U);
  EXPECT_EQ(b.write(0x1016, 0, 2, 1), kAbortReadOnly);
  EXPECT_EQ(b.write(0x1016, 1, 0x01000064, 4), kAbortValueRange);  // reserved bits 24-31
  EXPECT_EQ(b.write(0x1016, 1, 0x00800064, 4), kAbortValueRange);  // node id 128
}

TEST(VirtualDrive, DefaultPdosIncludeValidOnesTheMasterMustDisable) {
  DriveBench b;
  for (std::uint16_t comm : {0x1401, 0x1802})
    EXPECT_EQ(b.read(comm, 1) & kPdoInvalid, 0U) << std::hex << comm;  // valid out of reset
  for (std::uint16_t comm : {0x1400, 0x1402, 0x1403, 0x1800, 0x1801, 0x1803})
    EXPECT_NE(b.read(comm, 1) & kPdoInvalid, 0U) << std::hex << comm;
  EXPECT_EQ(b.read(0x1A02, 1), kMapStatusword);
  // Setting bit 31 alone (read-modify-write) is accepted on a valid PDO.
  EXPECT_EQ(b.write(0x1802, 1, b.read(0x1802, 1) | kPdoInvalid, 4), 0U);
}

TEST(VirtualDrive, ModeDisplayFollowsAfterTheSwitchTime) {
  DriveBench b;  // sim.mode_switch_ms default 12
  b.tick_at(100 * kMs);
  EXPECT_EQ(b.read(0x6061, 0), 0U);
  EXPECT_EQ(b.write(0x6060, 0, 8, 1), 0U);
  EXPECT_EQ(b.read(0x6061, 0), 0U);  // not yet
  EXPECT_LE(b.drive().next_due_ns(), 112 * kMs);
  b.tick_at(111 * kMs);
  EXPECT_EQ(b.read(0x6061, 0), 0U);
  b.tick_at(112 * kMs);
  EXPECT_EQ(b.read(0x6061, 0), 8U);
}

TEST(VirtualDrive, MasterHeartbeatLossQuickStopsWithEmcyAndHolds) {
  DriveBench b;
  // Not armed before the first heartbeat: no timeout however long the silence.
  b.tick_at(500 * kMs);
  EXPECT_FALSE(b.drive().master_lost());
  EXPECT_EQ(b.drive().state(), Cia402State::kOperationEnabled);
  b.handle(encode_heartbeat(126, NmtState::kOperational), 510 * kMs);  // someone else's
  b.tick_at(600 * kMs);
  EXPECT_FALSE(b.drive().master_lost());
  b.handle(encode_heartbeat(127, NmtState::kOperational), 600 * kMs);
  EXPECT_EQ(b.drive().next_due_ns(), std::min(b.drive().next_due_ns(), 650 * kMs + 1));
  b.tick_at(650 * kMs);  // exactly the consumer time: still fine
  EXPECT_FALSE(b.drive().master_lost());
  b.tick_at(651 * kMs);
  EXPECT_TRUE(b.drive().master_lost());
  EXPECT_EQ(b.drive().master_lost_at_ns(), 651 * kMs);
  const auto emcys = b.emcys();
  ASSERT_EQ(emcys.size(), 1U);
  EXPECT_EQ(emcys[0].error_code, kEmcyHeartbeatError);
  EXPECT_EQ(emcys[0].error_register, kErrRegGeneric | kErrRegCommunication);
  EXPECT_EQ(b.drive().state(), Cia402State::kQuickStopActive);
  const double held = b.drive().position();
  b.tick_at(900 * kMs);
  EXPECT_EQ(b.drive().state(), Cia402State::kQuickStopActive);  // option 6: stays, holding
  EXPECT_EQ(b.drive().position(), held);
  EXPECT_EQ(b.drive().velocity(), 0.0);
  EXPECT_TRUE(b.emcys().empty());  // one EMCY per loss
  // The master comes back: error reset EMCY; the 402 state stays until commanded.
  b.handle(encode_heartbeat(127, NmtState::kOperational), 910 * kMs);
  EXPECT_FALSE(b.drive().master_lost());
  ASSERT_EQ(b.emcys().size(), 1U);
  EXPECT_EQ(b.emcys()[0].error_code, 0x0000);
  EXPECT_EQ(b.drive().state(), Cia402State::kQuickStopActive);
}

TEST(VirtualDrive, CommunicationLossReactionFollows6007And605A) {
  {
    DriveBench b(abort_connection_option::kFault);
    b.handle(encode_heartbeat(127, NmtState::kOperational), 10 * kMs);
    b.tick_at(61 * kMs);
    EXPECT_EQ(b.drive().state(), Cia402State::kFaultReactionActive);
    ASSERT_EQ(b.emcys().size(), 1U);
    EXPECT_EQ(b.emcys()[0].error_code, kEmcyHeartbeatError);
    EXPECT_NE(b.emcys()[0].error_register & kErrRegCommunication, 0);
    b.tick_at(70 * kMs);
    EXPECT_EQ(b.drive().state(), Cia402State::kFault);
  }
  {
    DriveBench b(abort_connection_option::kQuickStop, quick_stop_option::kRampThenDisable);
    b.handle(encode_heartbeat(127, NmtState::kOperational), 10 * kMs);
    b.tick_at(61 * kMs);
    b.tick_at(70 * kMs);  // stopped: option 2 ends in switch on disabled
    EXPECT_EQ(b.drive().state(), Cia402State::kSwitchOnDisabled);
  }
  {
    // A drive that is not powered (switch on disabled) only reports the loss.
    DriveBench b(abort_connection_option::kFault);
    EXPECT_EQ(b.write(0x6040, 0, 0x00, 2), 0U);  // disable voltage
    EXPECT_EQ(b.drive().state(), Cia402State::kSwitchOnDisabled);
    b.handle(encode_heartbeat(127, NmtState::kOperational), 10 * kMs);
    b.tick_at(61 * kMs);
    EXPECT_TRUE(b.drive().master_lost());
    ASSERT_EQ(b.emcys().size(), 1U);
    EXPECT_EQ(b.emcys()[0].error_code, kEmcyHeartbeatError);
    EXPECT_EQ(b.drive().state(), Cia402State::kSwitchOnDisabled);
  }
  {
    // NMT leaving operational while enabled is a communication loss too.
    DriveBench b(abort_connection_option::kQuickStop);
    b.handle(encode_nmt(NmtCommand::kEnterPreOperational, 3));
    EXPECT_EQ(b.drive().state(), Cia402State::kQuickStopActive);
  }
}

}  // namespace
