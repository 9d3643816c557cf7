// The CAN log reader against logs as can-utils writes them. The fixtures under data/ follow
// candump.c and lib.c (snprintf_canframe) byte for byte: "(%010llu.%06llu) " (9 decimals with
// -N, "%03llu" seconds with -t z), the interface right-aligned to the longest name seen
// ("%*s "), the frame, then " R"/" T" with -x; drop notes with -d. What wrote each:
//
//   candump_l_two_interfaces.log   candump -l -d can0 vcan10   (names padded to 6 from the start)
//   candump_L_x_any.log            candump -L -x any           (the width grows as names appear)
//   candump_l_nanoseconds.log      candump -l -N can0
//   candump_l_relative.log         candump -l -t z can0
//
// The bad_*.log fixtures are such logs with one line damaged; torn_tail.log ends mid-line.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rhp/hal/can/can_log.h"
#include "rhp/hal/can/can_log_record.h"

namespace {

using namespace rhp::hal::can;

const std::string kData = RHP_TEST_DATA_DIR;

std::uint64_t count(const CanLogSummary& s, const std::string& iface, CanLogFrameClass k) {
  const auto it = s.interfaces.find(iface);
  return it == s.interfaces.end() ? 0 : it->second.frames[static_cast<std::size_t>(k)];
}

TEST(CanLogRecord, ReadsEveryFrameKindCandumpWrites) {
  const CanLogRecord classic = parse_log_record("(1700000000.000100)   can0 123#DEADBEEF", 1);
  EXPECT_EQ(classic.iface, "can0");
  EXPECT_EQ(classic.timestamp_ns, 1'700'000'000'000'100'000LL);
  EXPECT_EQ(classic.id, 0x123U);
  EXPECT_EQ(classic.len, 4);
  EXPECT_EQ(classic.data[0], 0xDE);
  EXPECT_EQ(classify(classic), CanLogFrameClass::kClassic);

  const CanLogRecord extended = parse_log_record("(1.000000) vcan10 12345678#0102", 1);
  EXPECT_TRUE(extended.extended);
  EXPECT_EQ(extended.id, 0x12345678U);
  EXPECT_EQ(classify(extended), CanLogFrameClass::kExtended);

  const CanLogRecord remote = parse_log_record("(1.000000) can0 701#R4", 1);
  EXPECT_TRUE(remote.rtr);
  EXPECT_EQ(remote.len, 4);
  EXPECT_EQ(classify(remote), CanLogFrameClass::kRemote);

  const CanLogRecord remote_raw = parse_log_record("(1.000000) can0 12345678#R8_F", 1);
  EXPECT_TRUE(remote_raw.rtr);
  EXPECT_EQ(remote_raw.len, 8);
  EXPECT_EQ(remote_raw.raw_dlc, 15);

  const CanLogRecord raw_dlc = parse_log_record("(1.000000) can0 123#1122334455667788_C", 1);
  EXPECT_EQ(raw_dlc.len, 8);
  EXPECT_EQ(raw_dlc.raw_dlc, 12);

  const CanLogRecord fd = parse_log_record("(1.000000) can0 123##5112233445566778899AABBCC", 1);
  EXPECT_TRUE(fd.fd);
  EXPECT_EQ(fd.fd_flags, kCanFdBrs | kCanFdFdf);
  EXPECT_EQ(fd.len, 12);
  EXPECT_EQ(fd.data[11], 0xCC);
  EXPECT_EQ(classify(fd), CanLogFrameClass::kFd);
  CanFrame classic_only;
  EXPECT_FALSE(to_classic_frame(fd, classic_only));

  const CanLogRecord fd_empty = parse_log_record("(1.000000) can0 1ABCDEF0##4", 1);
  EXPECT_TRUE(fd_empty.fd);
  EXPECT_TRUE(fd_empty.extended);
  EXPECT_EQ(fd_empty.len, 0);

  const CanLogRecord error = parse_log_record("(1.000000) can0 20000004#0004000000000000", 1);
  EXPECT_TRUE(error.error);
  EXPECT_EQ(error.id, 0x4U);
  EXPECT_EQ(classify(error), CanLogFrameClass::kError);

  const CanLogRecord sent = parse_log_record("(1.000000) can0 456#2233 T", 1);
  EXPECT_EQ(sent.direction, CanLogDirection::kTransmitted);
  const CanLogRecord received = parse_log_record("(1.000000) can0 123#R R", 1);
  EXPECT_EQ(received.direction, CanLogDirection::kReceived);
  EXPECT_TRUE(received.rtr);

  const CanLogRecord ns = parse_log_record("(1700000000.000000100) can0 123#00", 1);
  EXPECT_EQ(ns.timestamp_ns, 1'700'000'000'000'000'100LL);

  const CanLogRecord drop =
      parse_log_record("DROPCOUNT: dropped 1 CAN frame on 'can0' socket (total drops 9)", 1);
  EXPECT_EQ(drop.kind, CanLogLineKind::kDropNote);
  EXPECT_EQ(drop.iface, "can0");
  EXPECT_EQ(drop.dropped_frames, 1U);
}

TEST(CanLogRecord, MalformedLinesNameTheirLineAndTheProblem) {
  struct Case {
    const char* line;
    const char* problem;
  };
  const Case cases[] = {
      {"(1.000000) can0 123##5001122334455667788", "CAN FD length 9"},
      {"(1.000000) can0 123#0011_C", "raw DLC ('_') follows only a length of 8"},
      {"(1.000000) can0 123#1122334455667788_5", "raw DLC must be 9..F"},
      {"(1.000000) can0 123#00 X", "' R' or ' T'"},
      {"(1.000000) can0 12345#80:00:11223344#AABB", "CAN XL frames are not supported"},
      {"(1.000000) can0 123##", "CAN FD flags"},
      {"(1.000000) can0 701#R9", "remote frame length above 8"},
      {"(1.00000) can0 123#00", "6 decimals"},
      {"(1.000000)can0 123#00", "space after the timestamp"},
      {"(1.000000) can0 123#0", "odd number"},
      {"(1.000000) can0 800#00", "above 0x7FF"},
      {"(1.000000) can0 20000004##4", "error frame cannot be a CAN FD"},
      {"# a comment", "'('"},
      {"DROPCOUNT: dropped x", "dropped frame count"},
  };
  for (const Case& c : cases) {
    try {
      (void)parse_log_record(c.line, 7, "f.log");
      ADD_FAILURE() << "accepted: " << c.line;
    } catch (const CanLogError& e) {
      EXPECT_EQ(e.line(), 7U);
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("f.log:7: ", 0), 0U) << what;
      EXPECT_NE(what.find(c.problem), std::string::npos) << what;
    }
  }
}

TEST(CanLogRecord, ClassicPathStillReadsWhatTheLoggerWritesAndRefusesFd) {
  CanFrame frame = make_frame(0x181, {1, 2, 3});
  frame.timestamp_ns = 1'700'000'000'000'001'000LL;
  const std::string line = format_log_line(frame, "vcan0");
  EXPECT_EQ(line, "(1700000000.000001) vcan0 181#010203");
  const CanLogEntry entry = parse_log_line(line, 1);
  EXPECT_EQ(entry.frame.id, 0x181U);
  EXPECT_EQ(entry.frame.len, 3);
  EXPECT_THROW((void)parse_log_line("(1.000000) can0 123##100", 1), CanLogError);
}

TEST(CanLogRecord, AnyDamagedLineIsParsedOrRefusedNeverAnythingElse) {
  const std::string lines[] = {
      "(1700000000.000100)   can0 123#DEADBEEF",
      "(1700000000.000350) vcan10 123##5112233445566778899AABBCC",
      "(1700000000.001000) vcan10 12345678#R8_F T",
      "DROPCOUNT: dropped 3 CAN frames on 'can0' socket (total drops 3)",
  };
  const char replacements[] = {'\0', ' ', '#', '_', '.', 'R', 'T', '(', ')', 'G', '9', '\''};
  std::size_t refused = 0;
  for (const std::string& line : lines) {
    for (std::size_t at = 0; at <= line.size(); ++at) {
      std::vector<std::string> variants = {line.substr(0, at)};
      for (const char c : replacements) {
        std::string damaged = line;
        if (at < line.size()) damaged[at] = c;
        variants.push_back(damaged);
        variants.push_back(line.substr(0, at) + c + line.substr(at));
      }
      for (const std::string& variant : variants) {
        try {
          const CanLogRecord record = parse_log_record(variant, 3, "m.log");
          EXPECT_LE(record.len, kCanFdMaxData);
        } catch (const CanLogError& e) {
          EXPECT_EQ(std::string(e.what()).rfind("m.log:3: ", 0), 0U) << e.what();
          ++refused;
        }
      }
    }
  }
  EXPECT_GT(refused, 0U);
}

TEST(CanLogCheck, TwoInterfacesOfCandumpL) {
  const CanLogSummary s = check_log_file(kData + "/candump_l_two_interfaces.log");
  ASSERT_TRUE(s.ok()) << s.error;
  EXPECT_EQ(s.frames, 10U);
  EXPECT_EQ(s.drop_notes, 1U);
  ASSERT_EQ(s.interfaces.size(), 2U);
  EXPECT_EQ(count(s, "can0", CanLogFrameClass::kClassic), 3U);
  EXPECT_EQ(count(s, "can0", CanLogFrameClass::kRemote), 2U);
  EXPECT_EQ(count(s, "can0", CanLogFrameClass::kError), 1U);
  EXPECT_EQ(count(s, "vcan10", CanLogFrameClass::kExtended), 1U);
  EXPECT_EQ(count(s, "vcan10", CanLogFrameClass::kFd), 2U);
  EXPECT_EQ(count(s, "vcan10", CanLogFrameClass::kRemote), 1U);
  EXPECT_EQ(s.interfaces.at("can0").dropped, 3U);
  EXPECT_EQ(s.first_stamp_ns, 1'700'000'000'000'100'000LL);
  EXPECT_EQ(s.last_stamp_ns, 1'700'000'000'001'000'000LL);
  // Line 5 (vcan10's socket) is stamped 50 µs before line 4 (can0's).
  EXPECT_EQ(s.backward_steps, 1U);
  EXPECT_EQ(s.first_backward_line, 5U);
  EXPECT_EQ(s.largest_backward_step_ns, 50'000);
  EXPECT_FALSE(s.torn_tail);
  const std::string text = format_summary(s);
  EXPECT_NE(text.find("go backwards 1 times"), std::string::npos) << text;
}

TEST(CanLogCheck, DirectionsOfCandumpLx) {
  const CanLogSummary s = check_log_file(kData + "/candump_L_x_any.log");
  ASSERT_TRUE(s.ok()) << s.error;
  EXPECT_EQ(s.frames, 5U);
  EXPECT_EQ(s.interfaces.at("can0").received, 2U);
  EXPECT_EQ(s.interfaces.at("can0").transmitted, 2U);
  EXPECT_EQ(s.interfaces.at("vcan10").received, 1U);
  EXPECT_EQ(count(s, "vcan10", CanLogFrameClass::kFd), 1U);
  EXPECT_EQ(s.backward_steps, 0U);
}

TEST(CanLogCheck, NanosecondAndRelativeStamps) {
  const CanLogSummary ns = check_log_file(kData + "/candump_l_nanoseconds.log");
  ASSERT_TRUE(ns.ok()) << ns.error;
  EXPECT_EQ(ns.last_stamp_ns - ns.first_stamp_ns, 100);
  const CanLogSummary rel = check_log_file(kData + "/candump_l_relative.log");
  ASSERT_TRUE(rel.ok()) << rel.error;
  EXPECT_EQ(rel.first_stamp_ns, 0);
  EXPECT_EQ(rel.last_stamp_ns, 1'500'000'000);
}

TEST(CanLogCheck, BadFixturesNameTheirLine) {
  const std::pair<const char*, std::size_t> cases[] = {
      {"bad_fd_length.log", 2}, {"bad_direction_mark.log", 3}, {"bad_raw_dlc.log", 2},
      {"bad_can_xl.log", 3},    {"bad_comment.log", 2},
  };
  for (const auto& [file, line] : cases) {
    const std::string path = kData + "/" + file;
    const CanLogSummary s = check_log_file(path);
    EXPECT_FALSE(s.ok()) << file;
    EXPECT_EQ(s.error.rfind(path + ":" + std::to_string(line) + ": ", 0), 0U) << s.error;
  }
  const CanLogSummary missing = check_log_file(kData + "/no_such.log");
  EXPECT_FALSE(missing.ok());
  EXPECT_NE(missing.error.find("no_such.log: cannot open"), std::string::npos) << missing.error;
}

TEST(CanLogCheck, TornLastLineIsReportedNotCounted) {
  const CanLogSummary s = check_log_file(kData + "/torn_tail.log");
  ASSERT_TRUE(s.ok()) << s.error;
  EXPECT_EQ(s.frames, 2U);
  EXPECT_TRUE(s.torn_tail);
  EXPECT_EQ(s.torn_tail_bytes, 30U);
}

}  // namespace
