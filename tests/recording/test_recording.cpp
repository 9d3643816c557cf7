// The session format, the recorder on virtual time, the reader's verdicts on damaged files and
// the manifest's validation.
#include <gtest/gtest.h>
#include <sched.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rhp/hal/can/can_log.h"
#include "rhp/lockfree/clock.h"
#include "rhp/recording/format.h"
#include "rhp/recording/session_reader.h"
#include "rhp/recording/session_recorder.h"
#include "session_test_support.h"

namespace {

using namespace rhp::recording;
using rhp::lockfree::ManualClock;
using rhp::recording::testing::read_bytes;
using rhp::recording::testing::TempSessionDir;
using rhp::recording::testing::write_bytes;

constexpr std::int64_t kStartNs = 5 * rhp::lockfree::kNsPerSecond;

RecorderOptions options_for(const TempSessionDir& dir, const ManualClock& clock) {
  RecorderOptions o;
  o.directory = dir.path();
  o.info.config_text = "arm:\n  rate_hz: 250\n";
  o.info.model_hash = "sha256:feed";
  o.info.software_version = "test-1";
  o.flush_period_ms = 5;
  o.clock = &clock;
  return o;
}

std::string telemetry_json(int cycle) {
  return "{\"cycle\":" + std::to_string(cycle) +
         ",\"wake_latency_ns\":" + std::to_string(1000 + cycle) + "}";
}

/// Records `count` telemetry records 1 ms apart (and one scene, one event) and closes.
void record_telemetry(const TempSessionDir& dir, int count) {
  ManualClock clock(kStartNs);
  SessionRecorder recorder(options_for(dir, clock));
  SessionRecorder::Producer& producer = recorder.add_producer({"control", 256, 1024});
  ASSERT_TRUE(producer.try_record(Stream::kScene, kSceneStateType, "{\"objects\":[]}"));
  for (int i = 0; i < count; ++i) {
    clock.advance(1'000'000);
    ASSERT_TRUE(producer.try_record(Stream::kTelemetry, kTelemetryCycleType, telemetry_json(i)));
  }
  ASSERT_TRUE(producer.try_record(Stream::kEvents, kEventType, "{\"kind\":\"hold\"}"));
  recorder.stop();
  EXPECT_TRUE(recorder.status().ok) << recorder.status().error;
}

std::vector<Record> read_all(const std::string& path, ReadResult& final_result) {
  StreamReader reader(path);
  std::vector<Record> records;
  Record record;
  while ((final_result = reader.next(record)) == ReadResult::kRecord) records.push_back(record);
  return records;
}

const StreamReport& stream_report(const SessionReport& report, const std::string& name) {
  for (const StreamReport& s : report.streams) {
    if (s.name == name) return s;
  }
  static const StreamReport missing;
  ADD_FAILURE() << "no report for stream " << name;
  return missing;
}

TEST(SessionFormat, Crc32cMatchesTheCastagnoliCheckValue) {
  EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);
  // Incremental use gives the same value as one pass.
  EXPECT_EQ(crc32c("6789", 4, crc32c("12345", 5)), 0xE3069283u);
  EXPECT_EQ(crc32c("", 0), 0u);
  EXPECT_EQ(crc32c_portable("123456789", 9), 0xE3069283u);
}

TEST(SessionFormat, Crc32cEqualsTheTableReferenceAtEveryLengthAndAlignment) {
  std::vector<unsigned char> bytes(1100);
  std::uint32_t state = 12345;
  for (unsigned char& b : bytes) {
    state = state * 1103515245u + 12345u;
    b = static_cast<unsigned char>(state >> 16);
  }
  for (std::size_t offset = 0; offset < 8; ++offset)
    for (std::size_t size = 0; size + offset <= bytes.size(); size += 1 + size / 7) {
      const unsigned char* p = bytes.data() + offset;
      ASSERT_EQ(crc32c(p, size), crc32c_portable(p, size)) << offset << " " << size;
      ASSERT_EQ(crc32c(p, size, 0xDEADBEEFu), crc32c_portable(p, size, 0xDEADBEEFu));
    }
}

TEST(SessionFormat, StreamNamesRoundTrip) {
  for (const Stream stream : kAllStreams) {
    EXPECT_EQ(parse_stream(to_string(stream)), stream);
    EXPECT_EQ(stream_file_name(stream), std::string(to_string(stream)) + ".rec");
  }
  EXPECT_FALSE(parse_stream("lidar").has_value());
}

TEST(SessionRecorder, RecordsReadBackInOrderWithStampsTypesAndPayloads) {
  TempSessionDir dir;
  record_telemetry(dir, 50);
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> records = read_all(dir.file("telemetry.rec"), end);
  EXPECT_EQ(end, ReadResult::kEnd);
  ASSERT_EQ(records.size(), 50u);
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(records[i].payload, telemetry_json(i));
    EXPECT_EQ(records[i].type, kTelemetryCycleType);
    EXPECT_EQ(records[i].stamp_ns, kStartNs + (i + 1) * 1'000'000);
  }
  EXPECT_EQ(records[0].offset, kFileHeaderBytes);
  EXPECT_EQ(records[1].offset,
            kFileHeaderBytes + kRecordHeaderBytes + records[0].payload.size() + 4);

  const SessionReport report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  EXPECT_TRUE(report.closed_cleanly);
  EXPECT_EQ(stream_report(report, "telemetry").records, 50u);
  EXPECT_EQ(stream_report(report, "scene").records, 1u);
  EXPECT_EQ(stream_report(report, "events").records, 2u);  // the hold and the end record
  EXPECT_EQ(stream_report(report, "camera").records, 0u);
  EXPECT_EQ(stream_report(report, "telemetry").last_stamp_ns -
                stream_report(report, "telemetry").first_stamp_ns,
            49'000'000);
  ASSERT_TRUE(report.manifest.has_value());
  EXPECT_EQ(report.manifest->start_runtime_ns, kStartNs);
  EXPECT_EQ(report.manifest->software_version, "test-1");
  EXPECT_EQ(report.manifest->model_hash, "sha256:feed");
  EXPECT_EQ(report.manifest->config_text, "arm:\n  rate_hz: 250\n");
  EXPECT_FALSE(report.manifest->can_log.has_value());
}

TEST(SessionRecorder, ManifestIsInPlaceBeforeAnyRecordAndNoTempFileRemains) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  SessionRecorder recorder(options_for(dir, clock));
  const Manifest manifest = read_manifest(dir.path());  // while recording
  EXPECT_EQ(manifest.format_version, kFormatVersion);
  EXPECT_EQ(manifest.stream_files.size(), kStreamCount);
  EXPECT_EQ(manifest.runtime_clock, "other");
  EXPECT_FALSE(std::filesystem::exists(dir.file("manifest.json.tmp")));
  // wall - runtime maps the start to the wall clock of now (the clock is virtual: one read each).
  const std::int64_t wall_now = rhp::lockfree::realtime_now_ns();
  EXPECT_NEAR(static_cast<double>(manifest.start_runtime_ns + manifest.wall_minus_runtime_ns),
              static_cast<double>(wall_now), 5e9);
}

TEST(SessionRecorder, CameraFramesKeepTheirSequenceCaptureStampAndBytes) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  {
    SessionRecorder recorder(options_for(dir, clock));
    SessionRecorder::Producer& camera = recorder.add_producer({"camera", 4096, 8});
    for (std::uint64_t seq = 0; seq < 5; ++seq) {
      const std::string jpeg(100 + seq, static_cast<char>(0xD8 + seq));
      CameraFrameHeader header{seq + 40, kStartNs - 3'000'000 + static_cast<std::int64_t>(seq), 640,
                               480};
      ASSERT_TRUE(camera.try_record_camera(kCameraJpegType, header, jpeg));
      clock.advance(33'000'000);
    }
  }
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> frames = read_all(dir.file("camera.rec"), end);
  ASSERT_EQ(frames.size(), 5u);
  for (std::uint64_t seq = 0; seq < 5; ++seq) {
    CameraFrameHeader header;
    ASSERT_TRUE(decode_camera_header(frames[seq].payload, header));
    EXPECT_EQ(header.sequence, seq + 40);
    EXPECT_EQ(header.capture_ns, kStartNs - 3'000'000 + static_cast<std::int64_t>(seq));
    EXPECT_EQ(header.width, 640u);
    EXPECT_EQ(header.height, 480u);
    EXPECT_EQ(frames[seq].payload.substr(kCameraHeaderBytes),
              std::string(100 + seq, static_cast<char>(0xD8 + seq)));
    EXPECT_EQ(frames[seq].type, kCameraJpegType);
  }
  EXPECT_TRUE(check_session(dir.path()).ok());
}

TEST(SessionRecorder, OversizeAndOverflowingRecordsAreDroppedCountedAndNoted) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  {
    SessionRecorder recorder(options_for(dir, clock));
    SessionRecorder::Producer& producer = recorder.add_producer({"small", 32, 4});
    EXPECT_FALSE(producer.try_record(Stream::kEvents, kEventType, std::string(33, 'x')));
    EXPECT_EQ(producer.dropped(), 1u);
    // The writer drains every 5 ms of real time; with a 4-slot ring, 4 back-to-back records fit
    // unless a drain runs in between, and a fifth cannot fit before one.
    int accepted = 0;
    for (int i = 0; i < 1000; ++i)
      accepted += producer.try_record(Stream::kEvents, kEventType, "{}");
    EXPECT_EQ(producer.dropped(), 1u + static_cast<std::uint64_t>(1000 - accepted));
    recorder.flush();
    recorder.stop();
    // The accepted records, at least one drop note, and the end record.
    EXPECT_GE(recorder.records_written(Stream::kEvents), static_cast<std::uint64_t>(accepted) + 2);
  }
  const SessionReport report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  // The drop notes add up to the producer's drops, whatever the drains' timing was.
  std::uint64_t accepted_records = 0;
  ReadResult end = ReadResult::kRecord;
  for (const Record& r : read_all(dir.file("events.rec"), end)) {
    if (r.type == kEventType) ++accepted_records;
  }
  EXPECT_EQ(report.records_dropped, 1u + 1000u - accepted_records);
}

TEST(SessionReader, JsonReportCarriesTheVerdictPerStream) {
  TempSessionDir dir;
  record_telemetry(dir, 10);
  const std::string path = dir.file("telemetry.rec");
  const std::string bytes = read_bytes(path);
  write_bytes(path, bytes.substr(0, bytes.size() - 7));
  const nlohmann::json j = nlohmann::json::parse(report_json(check_session(dir.path())));
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_EQ(j["streams"]["telemetry"]["records"].get<int>(), 9);
  EXPECT_TRUE(j["streams"]["telemetry"]["torn_tail"].get<bool>());
  EXPECT_FALSE(j["streams"]["scene"]["torn_tail"].get<bool>());
  EXPECT_NEAR(j["streams"]["telemetry"]["span_s"].get<double>(), 0.008, 1e-9);
  EXPECT_EQ(j["software_version"].get<std::string>(), "test-1");
  EXPECT_TRUE(j["errors"].empty());
}

TEST(SessionReader, CorruptByteInTheMiddleIsAnErrorNamingFileAndOffset) {
  TempSessionDir dir;
  record_telemetry(dir, 20);
  const std::string path = dir.file("telemetry.rec");
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> records = read_all(path, end);
  ASSERT_EQ(records.size(), 20u);
  std::string bytes = read_bytes(path);
  // One payload byte of record 7.
  bytes[records[7].offset + kRecordHeaderBytes + 3] ^= 0x20;
  write_bytes(path, bytes);

  const SessionReport report = check_session(dir.path());
  EXPECT_FALSE(report.ok());
  ASSERT_EQ(report.errors.size(), 1u) << format_report(report);
  const std::string expected = path + ": offset " + std::to_string(records[7].offset) + ":";
  EXPECT_EQ(report.errors[0].rfind(expected, 0), 0u) << report.errors[0];
  EXPECT_NE(report.errors[0].find("payload CRC mismatch"), std::string::npos);
  EXPECT_EQ(stream_report(report, "telemetry").records, 7u);  // the intact records before it
}

TEST(SessionReader, CorruptLengthIsAnErrorNotATornTail) {
  TempSessionDir dir;
  record_telemetry(dir, 20);
  const std::string path = dir.file("telemetry.rec");
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> records = read_all(path, end);
  std::string bytes = read_bytes(path);
  // Record 12's length made huge: read naively it would run past the end like a torn record.
  bytes[records[12].offset + 6] = 0x7F;
  write_bytes(path, bytes);
  const SessionReport report = check_session(dir.path());
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.errors[0].find("offset " + std::to_string(records[12].offset) +
                                  ": record header CRC mismatch"),
            std::string::npos)
      << report.errors[0];
  EXPECT_FALSE(stream_report(report, "telemetry").torn_tail);
}

TEST(SessionReader, TruncatedLastRecordIsAcceptedAsATornTail) {
  TempSessionDir dir;
  record_telemetry(dir, 20);
  const std::string path = dir.file("telemetry.rec");
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> records = read_all(path, end);
  const std::string bytes = read_bytes(path);
  for (const std::size_t keep : {std::size_t{5}, kRecordHeaderBytes + 2}) {
    write_bytes(path, bytes.substr(0, records[19].offset + keep));
    const SessionReport report = check_session(dir.path());
    EXPECT_TRUE(report.ok()) << format_report(report);
    const StreamReport& telemetry = stream_report(report, "telemetry");
    EXPECT_TRUE(telemetry.torn_tail);
    EXPECT_EQ(telemetry.records, 19u);
    EXPECT_EQ(telemetry.torn_offset, records[19].offset);
    EXPECT_EQ(telemetry.torn_bytes, keep);
    EXPECT_NE(format_report(report).find("last partial record lost"), std::string::npos);
  }
}

TEST(SessionReader, TornEventsStreamMeansNotClosedCleanly) {
  TempSessionDir dir;
  record_telemetry(dir, 3);
  const std::string path = dir.file("events.rec");
  const std::string bytes = read_bytes(path);
  write_bytes(path, bytes.substr(0, bytes.size() - 3));  // the end record loses its CRC
  const SessionReport report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  EXPECT_FALSE(report.closed_cleanly);
}

TEST(SessionReader, StampGoingBackwardsIsAnError) {
  TempSessionDir dir;
  record_telemetry(dir, 4);
  const std::string path = dir.file("telemetry.rec");
  ReadResult end = ReadResult::kRecord;
  const std::vector<Record> records = read_all(path, end);
  std::string bytes = read_bytes(path);
  // Rewrite record 2's header with an earlier stamp and a matching header CRC.
  unsigned char header[kRecordHeaderBytes];
  encode_record_header(static_cast<std::uint32_t>(records[2].payload.size()), records[2].type,
                       records[0].stamp_ns - 1, header);
  bytes.replace(records[2].offset, kRecordHeaderBytes, reinterpret_cast<const char*>(header),
                kRecordHeaderBytes);
  write_bytes(path, bytes);
  const SessionReport report = check_session(dir.path());
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.errors[0].find("offset " + std::to_string(records[2].offset)),
            std::string::npos);
  EXPECT_NE(report.errors[0].find("before the previous record"), std::string::npos);
}

TEST(SessionReader, BadStreamFileHeaderIsNamed) {
  TempSessionDir dir;
  record_telemetry(dir, 2);
  const std::string path = dir.file("scene.rec");
  std::string bytes = read_bytes(path);
  bytes[2] = 'X';
  write_bytes(path, bytes);
  try {
    StreamReader reader(path);
    FAIL() << "a damaged file header was accepted";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": bad file header"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(check_session(dir.path()).ok());
}

TEST(SessionReader, MissingStreamFileIsAnError) {
  TempSessionDir dir;
  record_telemetry(dir, 2);
  std::filesystem::remove(dir.file("decision.rec"));
  const SessionReport report = check_session(dir.path());
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.errors[0].find(dir.file("decision.rec") + ": cannot open"), std::string::npos);
}

// ---- manifest ----

std::string fixture(const std::string& name) {
  return read_bytes(std::string(RHP_TEST_DATA_DIR) + "/" + name);
}

TEST(SessionManifest, GoodFixtureParses) {
  const Manifest m = parse_manifest(fixture("manifest_good.json"), "manifest_good.json");
  EXPECT_EQ(m.format_version, 1);
  EXPECT_EQ(m.software_version, "v0.1.0");
  EXPECT_EQ(m.start_runtime_ns, 1'000'000'000);
  EXPECT_EQ(m.wall_minus_runtime_ns, 1'700'000'000'000'000'000);
  EXPECT_EQ(m.stream_files.at(Stream::kCamera), "camera.rec");
  EXPECT_EQ(m.can_log, std::optional<std::string>("can.log"));
  EXPECT_EQ(m.flush_period_ms, 20);
  EXPECT_EQ(m.overrides.at("executive.lead_ms"), "150");
  EXPECT_EQ(m.overrides.at("executive.replan_budget_ms"), "60");
  EXPECT_EQ(m.overrides.size(), 2u);
}

struct BadManifest {
  const char* file;
  const char* expected;  ///< must appear in the error
};

class SessionManifestBad : public ::testing::TestWithParam<BadManifest> {};

TEST_P(SessionManifestBad, IsRefusedNamingFileAndField) {
  const BadManifest& bad = GetParam();
  try {
    (void)parse_manifest(fixture(bad.file), bad.file);
    FAIL() << bad.file << " was accepted";
  } catch (const SessionError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(bad.file, 0), 0u) << what;
    EXPECT_NE(what.find(bad.expected), std::string::npos) << what;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Fixtures, SessionManifestBad,
    ::testing::Values(BadManifest{"manifest_bad_version.json", "'format_version' is 2"},
                      BadManifest{"manifest_bad_format.json", "'format' is \"mcap\""},
                      BadManifest{"manifest_missing_start.json", "'start_runtime_ns' is missing"},
                      BadManifest{"manifest_wrong_type.json",
                                  "'wall_minus_runtime_ns' must be an integer"},
                      BadManifest{"manifest_unknown_stream.json", "unknown stream 'lidar'"},
                      BadManifest{"manifest_bad_override.json",
                                  "'overrides.executive.lead_ms' must be a string, is 150"},
                      BadManifest{"manifest_stream_path.json", "'streams.scene'"},
                      BadManifest{"manifest_bad_can_log.json", "'can_log'"},
                      BadManifest{"manifest_truncated.json", "not valid JSON"}));

TEST(SessionManifest, CheckerReportsABadManifestByFileAndField) {
  TempSessionDir dir;
  record_telemetry(dir, 2);
  write_bytes(dir.file("manifest.json"), fixture("manifest_missing_start.json"));
  const SessionReport report = check_session(dir.path());
  ASSERT_EQ(report.errors.size(), 1u);
  EXPECT_EQ(
      report.errors[0].rfind(dir.file("manifest.json") + ": clock: field 'start_runtime_ns'", 0),
      0u)
      << report.errors[0];
}

// ---- options and failures ----

TEST(SessionRecorder, BadOptionsAreRefusedNamingTheOption) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  RecorderOptions o = options_for(dir, clock);
  o.flush_period_ms = 0;
  try {
    SessionRecorder recorder(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("flush_period_ms = 0 is outside [1, 1000]"),
              std::string::npos);
  }
  o.flush_period_ms = 5;
  SessionRecorder recorder(o);
  EXPECT_THROW(recorder.add_producer({"p", 1024, 1000}), std::invalid_argument);  // not 2^k
  EXPECT_THROW(recorder.add_producer({"p", 8, 16}), std::invalid_argument);
  EXPECT_THROW(recorder.add_producer({"recorder", 64, 16}), std::invalid_argument);  // taken
}

TEST(SessionRecorder, WriterThreadPlacementIsAppliedOrRefusedWithTheCpus) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  RecorderOptions o = options_for(dir, clock);
  o.writer_cpus = {CPU_SETSIZE + 5};  // no such CPU: an empty set
  try {
    SessionRecorder recorder(o);
    FAIL() << "an impossible placement was accepted";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot place the writer thread on CPUs " +
                                         std::to_string(CPU_SETSIZE + 5)),
              std::string::npos)
        << e.what();
  }
  TempSessionDir other;
  o.directory = other.path();
  o.writer_cpus = {sched_getcpu()};  // a CPU this process may run on
  SessionRecorder recorder(o);
  SessionRecorder::Producer& producer = recorder.add_producer({"p", 64, 16});
  ASSERT_TRUE(producer.try_record(Stream::kEvents, kEventType, "{}"));
  recorder.flush();
  EXPECT_EQ(recorder.records_written(Stream::kEvents), 1u);
}

TEST(SessionRecorder, RefusesADirectoryThatHoldsASession) {
  TempSessionDir dir;
  record_telemetry(dir, 1);
  ManualClock clock(kStartNs);
  try {
    SessionRecorder again(options_for(dir, clock));
    FAIL() << "an existing session was overwritten";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("exists and is not empty"), std::string::npos);
  }
  EXPECT_TRUE(check_session(dir.path()).ok());
}

TEST(SessionRecorder, AFullDiskIsReportedNotThrownAndLaterRecordsAreCountedLost) {
  TempSessionDir dir;
  // In a child: the file-size limit (the stand-in for a full disk) would hit the test's own
  // output too.
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    signal(SIGXFSZ, SIG_IGN);  // write() then fails with EFBIG instead of killing the process
    rlimit limit{64 * 1024, 64 * 1024};
    setrlimit(RLIMIT_FSIZE, &limit);
    int code = 0;
    try {
      ManualClock clock(kStartNs);
      SessionRecorder recorder(options_for(dir, clock));
      // A ring that never fills (no drop notes) and one record a millisecond, so that several
      // drains succeed before the limit is reached.
      SessionRecorder::Producer& producer = recorder.add_producer({"big", 2048, 256});
      const std::string payload = "\"" + std::string(1500, 'p') + "\"";
      for (int i = 0; i < 200; ++i) {
        if (!producer.try_record(Stream::kScene, kSceneStateType, payload)) code |= 32;
        clock.advance(1000);
        usleep(1000);
      }
      recorder.flush();
      const RecorderStatus status = recorder.status();
      if (status.ok) code |= 1;
      if (status.error.find(dir.file("scene.rec") + ": write failed") == std::string::npos) {
        code |= 2;
      }
      if (status.records_lost == 0) code |= 4;
      if (recorder.records_written(Stream::kScene) + status.records_lost != 200) code |= 8;
    } catch (...) {
      code |= 16;
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "bit 1: no error reported, 2: error text, 4: nothing lost, "
                                       "8: counts, 16: exception, 32: ring full";
  // What reached the disk is still a readable session (a torn tail at most).
  const SessionReport report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  EXPECT_GT(stream_report(report, "scene").records, 0u);
  EXPECT_LT(stream_report(report, "scene").records, 200u);
}

// ---- CAN log ----

TEST(SessionCanLog, TheSessionsCanLogIsCheckedAndATornLastLineAccepted) {
  TempSessionDir dir;
  ManualClock clock(kStartNs);
  {
    RecorderOptions o = options_for(dir, clock);
    o.info.can_log = true;
    SessionRecorder recorder(o);
    rhp::hal::can::CanLogger logger(recorder.can_log_path(), 5, clock);
    rhp::hal::can::CanLogger::Channel& channel = logger.add_channel("loop:vcan0");
    for (int i = 0; i < 30; ++i) {
      ASSERT_TRUE(channel.push(rhp::hal::can::make_frame(0x181, {static_cast<std::uint8_t>(i)})));
      clock.advance(4'000'000);
    }
    logger.flush();
  }
  SessionReport report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  EXPECT_EQ(report.can_log.frames, 30u);
  EXPECT_EQ(report.can_log.last_stamp_ns - report.can_log.first_stamp_ns, 29 * 4'000'000);

  const std::string path = dir.file("can.log");
  const std::string log = read_bytes(path);
  write_bytes(path, log + "(1700000000.123456) vcan0 18");  // the logger died mid-line
  report = check_session(dir.path());
  EXPECT_TRUE(report.ok()) << format_report(report);
  EXPECT_TRUE(report.can_log.torn_tail);
  EXPECT_EQ(report.can_log.frames, 30u);

  // A damaged line in the middle is an error naming the line.
  std::string damaged = log;
  damaged.insert(log.find('\n') + 1, "garbage\n");
  write_bytes(path, damaged);
  report = check_session(dir.path());
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.errors[0].find(path + ":2:"), std::string::npos) << report.errors[0];
}

}  // namespace
