// `rhp replay`'s decision replay on a session recorded through rhpd's own path: the shipped
// cell's planner service (PlannerDecisionSource on its planner thread, anytime searches under
// real deadlines, some cut short mid-wave, ask-ahead requests re-rooted, requests superseded)
// and DaemonRecording's decision records. Every decision replays bit for bit; a changed roll-out
// count is reported consistently; a damaged record is refused naming the file and offset.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "rhp/app/agents.h"
#include "rhp/app/daemon_recording.h"
#include "rhp/app/planner_decision_source.h"
#include "rhp/app/session_replay.h"
#include "rhp/config/reader.h"
#include "rhp/hal/can/loopback.h"
#include "rhp/hal/canopen/codec.h"
#include "rhp/recording/session_reader.h"
#include "rhp/rt/rt_setup.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::app {
namespace {

const std::string kShippedCell = config::default_config_dir() + "/cell.yaml";

/// Waits (at most 120 s) for the decision of the newest request.
bool await_decision(PlannerDecisionSource& source, rt::Decision& decision) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < give_up) {
    if (source.poll(decision)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

struct RecordedSession {
  std::string directory;
  int decisions = 0;
  int cut_waves = 0;  ///< decisions whose last wave the deadline cut short
};

/// Records a session of planner decisions as rhpd does: two tasks, each a first decision from
/// the observed scene, then ask-ahead decisions re-rooted on the executing action, under
/// deadlines from 5 to 120 ms (some stop mid-wave), and a request superseded before it is
/// answered.
RecordedSession record_session(const std::string& sessions_dir) {
  const DaemonSettings settings = load_daemon_settings(kShippedCell);
  PlannerServiceOptions po = cell_planner_options(settings, kShippedCell);
  po.cpus = rt::thread_cpus();
  PlannerDecisionSource planner(make_heuristic("scripted", po.sim, po.space), po);
  DaemonRecordingOptions ro;
  ro.sessions_dir = sessions_dir;
  ro.config_path = kShippedCell;
  ro.heuristic = "scripted";
  DaemonRecording recording(ro);

  RecordedSession out;
  out.directory = recording.directory();
  const std::int64_t budgets_ms[] = {120, 5, 40, 12, 80, 25, 7};
  std::uint64_t id = 0;
  for (int task_index = 0; task_index < 2; ++task_index) {
    const sim::Task task = sim::TaskGenerator(po.sim.task, po.sim.world).generate(11, task_index);
    std::map<std::int32_t, sim::ObjectPrior> priors;
    for (std::size_t i = 0; i < task.objects.size(); ++i)
      priors[static_cast<std::int32_t>(i)] = {task.objects[i].mass_kg, task.objects[i].friction};
    planner.set_priors(priors);
    sim::World world(task, po.sim.world);
    scene::SceneState observed = world.scene_state();
    scene::ToolAction executing;
    for (int k = 0; k < 7; ++k) {
      rt::DecisionRequest request;
      request.root = observed;
      request.actions_taken = k;
      if (k > 0) {
        request.has_observed_start = true;
        request.observed_start = observed;
        request.executing = executing;
      }
      if ((task_index == 0 && k == 3) || (task_index == 1 && k == 0)) {
        // Superseded: a request answered by nobody, its search stopped (stale) by the next; the
        // second task's first one is the first search of its model.
        request.id = ++id;
        request.deadline_ns = lockfree::monotonic_now_ns() + 200'000'000;
        planner.request(request);
        std::this_thread::sleep_for(std::chrono::milliseconds(3));
        request.actions_taken = k + 1;  // a material change: the stale search stops
      }
      request.id = ++id;
      request.deadline_ns = lockfree::monotonic_now_ns() + budgets_ms[k] * 1'000'000;
      planner.request(request);
      rt::Decision decision;
      if (!await_decision(planner, decision)) throw std::runtime_error("no decision");
      recording.decision(decision_record_json(planner));
      ++out.decisions;
      if (decision_record_json(planner).contains("last_wave")) ++out.cut_waves;
      // The world acts on the decision; the next request asks ahead from its observation.
      executing = decision.ranked.front().action;
      (void)world.execute(executing);
      observed = world.scene_state();
    }
  }
  recording.stop();
  return out;
}

struct Replayed {
  int decisions = 0;
  int identical = 0;
  int exact_work = 0;
  std::string first_difference;
};

Replayed replay(const std::string& directory, const ReplaySearchChange& change,
                double start_s = 0.0) {
  const recording::Manifest manifest = recording::read_manifest(directory);
  DecisionReplayer replayer(directory, manifest, change);
  PlaybackOptions options;
  options.streams = {recording::Stream::kDecision};
  options.start_s = start_s;
  lockfree::ManualClock clock(manifest.start_runtime_ns);
  SessionPlayback playback(directory, manifest, options, clock);
  Replayed out;
  PlaybackRecord r;
  while (playback.next(r)) {
    const DecisionVerdict v = replayer.replay(
        parse_decision_record(r.record.payload, r.file, r.record.offset, r.record.stamp_ns));
    EXPECT_EQ(clock.now_ns(), r.record.stamp_ns);  // the virtual clock follows the stamps
    ++out.decisions;
    if (v.identical) ++out.identical;
    if (v.exact_work) ++out.exact_work;
    if (!v.identical && out.first_difference.empty())
      out.first_difference =
          "request " + std::to_string(v.request_id) + ": " + sim::to_string(v.recorded_action) +
          " value " + std::to_string(v.recorded_value) + " (" +
          std::to_string(v.recorded_rollouts) + " roll-outs) replayed as " +
          sim::to_string(v.replayed_action) + " value " + std::to_string(v.replayed_value) + " (" +
          std::to_string(v.replayed_rollouts) + ")";
  }
  return out;
}

class SessionReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ =
        new std::string((std::filesystem::temp_directory_path() /
                         ("rhp-replay-test-" + std::to_string(static_cast<long>(::getpid()))))
                            .string());
    std::filesystem::remove_all(*scratch_);
    session_ = new RecordedSession(record_session(*scratch_));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*scratch_);
    delete session_;
    delete scratch_;
  }
  static std::string* scratch_;
  static RecordedSession* session_;
};
std::string* SessionReplay::scratch_ = nullptr;
RecordedSession* SessionReplay::session_ = nullptr;

TEST_F(SessionReplay, EveryRecordedDecisionReplaysBitForBit) {
  const Replayed r = replay(session_->directory, {});
  EXPECT_EQ(r.decisions, session_->decisions);
  EXPECT_EQ(r.identical, r.decisions) << r.first_difference;
  EXPECT_EQ(r.exact_work, r.decisions);
  // The recording exercised what a count alone cannot replay: searches cut short mid-wave.
  std::cout << session_->cut_waves << " of " << session_->decisions
            << " decisions had their last wave cut short\n";
}

TEST_F(SessionReplay, ADecisionReplaysAloneWithoutTheDecisionsBeforeIt) {
  // From the middle of the first task: the planner's Worlds are built for a later request than
  // rhpd's were, and re-rooting starts from no earlier request.
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  std::vector<std::int64_t> stamps;
  {
    recording::StreamReader reader(session_->directory + "/decision.rec");
    recording::Record record;
    while (reader.next(record) == recording::ReadResult::kRecord) stamps.push_back(record.stamp_ns);
  }
  ASSERT_GE(stamps.size(), 4U);
  const double start_s = static_cast<double>(stamps[2] - manifest.start_runtime_ns) / 1e9 - 1e-6;
  const Replayed r = replay(session_->directory, {}, start_s);
  EXPECT_EQ(r.decisions, session_->decisions - 2);
  EXPECT_EQ(r.identical, r.decisions) << r.first_difference;
}

TEST_F(SessionReplay, DecisionsReplayedOnSeveralWorkersAreTheOnesOfOneInRecordedOrder) {
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  std::vector<RecordedDecision> recorded;
  {
    PlaybackOptions options;
    options.streams = {recording::Stream::kDecision};
    lockfree::ManualClock clock(manifest.start_runtime_ns);
    SessionPlayback playback(session_->directory, manifest, options, clock);
    PlaybackRecord r;
    while (playback.next(r))
      recorded.push_back(
          parse_decision_record(r.record.payload, r.file, r.record.offset, r.record.stamp_ns));
  }
  ASSERT_EQ(static_cast<int>(recorded.size()), session_->decisions);
  // Three workers over the decisions, taking verdicts as they come: more decisions than the
  // pool holds at once, so submit() waits for room.
  DecisionReplayPool pool(session_->directory, manifest, {}, 3);
  EXPECT_EQ(pool.workers(), 3);
  std::vector<DecisionVerdict> verdicts;
  for (const RecordedDecision& d : recorded) {
    pool.submit(d);
    for (DecisionVerdict& v : pool.take(false)) verdicts.push_back(std::move(v));
  }
  for (DecisionVerdict& v : pool.take(true)) verdicts.push_back(std::move(v));
  EXPECT_TRUE(pool.take(true).empty());
  ASSERT_EQ(verdicts.size(), recorded.size());
  for (std::size_t k = 0; k < recorded.size(); ++k) {
    EXPECT_EQ(verdicts[k].request_id, recorded[k].request_id) << k;  // recorded order
    EXPECT_TRUE(verdicts[k].identical) << "request " << recorded[k].request_id;
    EXPECT_TRUE(verdicts[k].exact_work) << "request " << recorded[k].request_id;
  }
}

TEST_F(SessionReplay, AWorkersErrorReachesTheCallerNamingTheRecord) {
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  PlaybackOptions options;
  options.streams = {recording::Stream::kDecision};
  lockfree::ManualClock clock(manifest.start_runtime_ns);
  SessionPlayback playback(session_->directory, manifest, options, clock);
  PlaybackRecord r;
  ASSERT_TRUE(playback.next(r));
  RecordedDecision d =
      parse_decision_record(r.record.payload, r.file, r.record.offset, r.record.stamp_ns);
  d.priors.clear();  // no prior for the root's objects: the planner cannot model it
  d.rerooted = false;
  DecisionReplayPool pool(session_->directory, manifest, {}, 2);
  pool.submit(d);
  try {
    (void)pool.take(true);
    FAIL() << "a root without priors was replayed";
  } catch (const recording::SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("offset " + std::to_string(d.offset)), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(DecisionReplayPool(session_->directory, manifest, {}, 0), ReplayOptionError);
}

TEST_F(SessionReplay, AnotherRolloutCountIsReportedAsAChangedSearch) {
  ReplaySearchChange change;
  change.rollouts = 3;
  const Replayed r = replay(session_->directory, change);
  EXPECT_EQ(r.decisions, session_->decisions);
  EXPECT_EQ(r.exact_work, 0);
  EXPECT_LE(r.identical, r.decisions);
  EXPECT_LT(r.identical, r.decisions) << "3 roll-outs instead of 8 or more changed nothing";
}

TEST_F(SessionReplay, AnActionIsScoredByRolloutsThatStartWithItAndTheSameSeedPairs) {
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  DecisionReplayer replayer(session_->directory, manifest, {});
  std::vector<RecordedDecision> decisions;
  {
    recording::StreamReader reader(session_->directory + "/decision.rec");
    recording::Record record;
    while (reader.next(record) == recording::ReadResult::kRecord)
      if (record.type == recording::kDecisionType)
        decisions.push_back(
            parse_decision_record(record.payload, reader.path(), record.offset, record.stamp_ns));
  }
  ASSERT_GE(decisions.size(), 2U);
  const RecordedDecision& d = decisions[1];
  const ActionValue a = replayer.evaluate_action(d, d.action, 16, 99);
  const ActionValue again = replayer.evaluate_action(d, d.action, 16, 99);
  EXPECT_EQ(a.rollouts, 16);
  EXPECT_EQ(a.mean, again.mean) << "the same action and seed: the same estimate";
  EXPECT_GT(a.standard_error, 0.0) << "perturbed worlds and a stochastic policy differ";
  EXPECT_LE(std::abs(a.mean), 1.0 + 1e-9) << "a discounted return within the rewards' bounds";
  // Another seed gives another estimate of the same value, within a few standard errors.
  const ActionValue other = replayer.evaluate_action(d, d.action, 16, 100);
  EXPECT_NE(other.mean, a.mean);
  EXPECT_LT(std::abs(other.mean - a.mean), 6.0 * (a.standard_error + other.standard_error) + 1e-3);
  // Another first action is another estimate.
  sim::Action turned = d.action;
  turned.dyaw = -turned.dyaw + 0.3;
  const ActionValue t = replayer.evaluate_action(d, turned, 16, 99);
  EXPECT_NE(t.mean, a.mean);
  EXPECT_THROW((void)replayer.evaluate_action(d, d.action, 0, 1), ReplayOptionError);
  // A count-limited re-plan of another length is what replay_count runs, and it leaves the
  // replayer's own search (the recorded one) unchanged.
  const DecisionVerdict shorter = replayer.replay_count(d, 0);
  EXPECT_TRUE(shorter.replayed_fallback);
  EXPECT_TRUE(replayer.replay(d).identical);
}

TEST_F(SessionReplay, ADamagedDecisionRecordIsRefusedNamingFileAndOffset) {
  const std::string copy = *scratch_ + "/damaged";
  std::filesystem::remove_all(copy);
  std::filesystem::copy(session_->directory, copy, std::filesystem::copy_options::recursive);
  const std::string file = copy + "/decision.rec";
  // The second record's offset, then one payload byte flipped.
  std::uint64_t second = 0;
  {
    recording::StreamReader reader(file);
    recording::Record record;
    ASSERT_EQ(reader.next(record), recording::ReadResult::kRecord);
    ASSERT_EQ(reader.next(record), recording::ReadResult::kRecord);
    second = record.offset;
  }
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(second + 24 + 10));
    char c = 0;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x20);
    f.seekp(static_cast<std::streamoff>(second + 24 + 10));
    f.write(&c, 1);
  }
  try {
    (void)replay(copy, {});
    FAIL() << "a damaged record was replayed";
  } catch (const recording::SessionError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file), std::string::npos) << what;
    EXPECT_NE(what.find("offset " + std::to_string(second)), std::string::npos) << what;
  }
}

TEST_F(SessionReplay, ARecordWithoutItsRootIsRefusedNamingFileAndOffset) {
  try {
    (void)parse_decision_record(R"({"request_id": 3, "seed": 1})", "decision.rec", 1234, 0);
    FAIL() << "a record without its fields was accepted";
  } catch (const recording::SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("decision.rec: offset 1234"), std::string::npos)
        << e.what();
  }
}

TEST_F(SessionReplay, AModelFileWhoseHashDiffersIsRefusedNamingBoth) {
  const std::string model = *scratch_ + "/other.pt";
  std::ofstream(model) << "not the recorded model";
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  ReplaySearchChange change;
  change.heuristic = model;
  try {
    DecisionReplayer replayer(session_->directory, manifest, change);
    FAIL() << "a model of another hash was accepted";
  } catch (const ReplayOptionError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(hash_file(model)), std::string::npos) << what;
    EXPECT_NE(what.find(manifest.model_hash), std::string::npos) << what;
  }
}

TEST_F(SessionReplay, StartAndEndSelectTheDecisionsInTheirWindow) {
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  std::vector<std::int64_t> stamps;
  {
    recording::StreamReader reader(session_->directory + "/decision.rec");
    recording::Record record;
    while (reader.next(record) == recording::ReadResult::kRecord) stamps.push_back(record.stamp_ns);
  }
  ASSERT_GE(stamps.size(), 4U);
  PlaybackOptions options;
  options.streams = {recording::Stream::kDecision};
  // A window from between decisions 1 and 2 to between decisions 3 and 4 holds 2 and 3.
  auto seconds = [&](std::int64_t ns) {
    return static_cast<double>(ns - manifest.start_runtime_ns) / 1e9;
  };
  options.start_s = (seconds(stamps[1]) + seconds(stamps[2])) / 2.0;
  options.end_s = (seconds(stamps[3]) + seconds(stamps[4])) / 2.0;
  lockfree::ManualClock clock(manifest.start_runtime_ns);
  SessionPlayback playback(session_->directory, manifest, options, clock);
  std::vector<std::int64_t> played;
  PlaybackRecord r;
  while (playback.next(r)) played.push_back(r.record.stamp_ns);
  EXPECT_EQ(played, (std::vector<std::int64_t>{stamps[2], stamps[3]}));
}

TEST_F(SessionReplay, PacedPlaybackTakesTheRecordedSpanOverTheRate) {
  const recording::Manifest manifest = recording::read_manifest(session_->directory);
  PlaybackOptions options;
  options.streams = {recording::Stream::kDecision};
  options.rate = 4.0;
  lockfree::ManualClock clock(manifest.start_runtime_ns);
  SessionPlayback playback(session_->directory, manifest, options, clock);
  const auto start = std::chrono::steady_clock::now();
  PlaybackRecord r;
  while (playback.next(r)) {
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double span_s =
      static_cast<double>(playback.last_stamp_ns() - playback.first_stamp_ns()) / 1e9;
  ASSERT_GT(span_s, 0.2);
  EXPECT_NEAR(wall_s, span_s / 4.0, 0.1 + span_s / 4.0 * 0.25);
}

TEST(ParseStreamList, NamesAnUnknownStreamAndTheKnownOnes) {
  PlaybackOptions o;
  parse_stream_list("scene,decision", o);
  EXPECT_EQ(o.streams,
            (std::set<recording::Stream>{recording::Stream::kScene, recording::Stream::kDecision}));
  EXPECT_FALSE(o.can);
  parse_stream_list("can", o);
  EXPECT_TRUE(o.can);
  EXPECT_FALSE(o.plays(recording::Stream::kScene));
  try {
    parse_stream_list("scene,vision", o);
    FAIL();
  } catch (const ReplayOptionError& e) {
    EXPECT_NE(std::string(e.what()).find("'vision'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("camera"), std::string::npos) << e.what();
  }
}

TEST(ParseCanIds, IdentifiersAndInclusiveRanges) {
  const CanIdFilter f = parse_can_ids("0x181,0x700-0x77f,42");
  EXPECT_TRUE(f.accepts(0x181));
  EXPECT_FALSE(f.accepts(0x182));
  EXPECT_TRUE(f.accepts(0x700));
  EXPECT_TRUE(f.accepts(0x77f));
  EXPECT_FALSE(f.accepts(0x780));
  EXPECT_TRUE(f.accepts(42));
  for (const char* bad : {"0x181,zz", "0x200-0x100", "0x40000000", ""}) {
    try {
      (void)parse_can_ids(bad);
      FAIL() << bad;
    } catch (const ReplayOptionError& e) {
      EXPECT_NE(std::string(e.what()).find("--can-ids"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(parse_interface_map("vcan0=can0,demo=loop:bench"),
            (std::map<std::string, std::string>{{"vcan0", "can0"}, {"demo", "loop:bench"}}));
  EXPECT_THROW((void)parse_interface_map("vcan0"), ReplayOptionError);
}

TEST(CanOutput, PutsRecordedFramesOnTheMappedLoopbackBus) {
  const std::string bus = "replay-test-" + std::to_string(static_cast<long>(::getpid()));
  hal::can::LoopbackBus listener(bus);
  CanOutput out("loop:unused-" + bus, {{"recorded0", "loop:" + bus}});
  hal::can::CanLogEntry entry;
  entry.iface = "recorded0";
  entry.frame.id = 0x181;
  entry.frame.len = 2;
  entry.frame.data = {0x27, 0x06};
  out.send(entry);
  EXPECT_EQ(out.sent(), 1U);
  // A new peer's connection is accepted on a wait, which then returns: poll until the frame.
  hal::can::CanFrame got;
  bool received = false;
  for (int i = 0; i < 100 && !received; ++i) {
    (void)listener.wait_readable(10);
    received = listener.receive(got);
  }
  ASSERT_TRUE(received);
  EXPECT_EQ(got.id, 0x181U);
  EXPECT_EQ(got.len, 2);
  EXPECT_EQ(got.data[0], 0x27);
}

TEST(CanopenReplay, DecodesDriveStatesAsTheMasterDoes) {
  CanopenReplay drives;
  hal::can::CanLogEntry e;
  e.frame = hal::canopen::encode_tpdo1(
      3, {hal::canopen::encode_statusword(hal::canopen::Cia402State::kSwitchOnDisabled), 0});
  drives.frame(e, 1);
  e.frame = hal::canopen::encode_tpdo1(
      3, {hal::canopen::encode_statusword(hal::canopen::Cia402State::kOperationEnabled), 10});
  drives.frame(e, 2);
  drives.frame(e, 3);
  e.frame = hal::canopen::encode_heartbeat(3, hal::canopen::NmtState::kOperational);
  drives.frame(e, 4);
  ASSERT_EQ(drives.drives().count(3), 1U);
  const DriveReplay& d = drives.drives().at(3);
  EXPECT_EQ(d.tpdos, 3U);
  EXPECT_EQ(d.heartbeats, 1U);
  ASSERT_EQ(d.transitions.size(), 2U);
  EXPECT_EQ(d.state, hal::canopen::Cia402State::kOperationEnabled);
  drives.telemetry(R"({"all_enabled": true})");
  drives.telemetry(R"({"all_enabled": false})");
  EXPECT_EQ(drives.telemetry_compared(), 2U);
  EXPECT_EQ(drives.telemetry_agreed(), 1U);
}

}  // namespace
}  // namespace rhp::app
