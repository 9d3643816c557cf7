#pragma once
// Playing a recorded rhpd session (docs/session-format.md) back through the same code
// (`rhp replay`):
//
//  - SessionPlayback reads the chosen streams of a session merged in stamp order and moves a
//    lockfree::ManualClock to each record's stamp, so whatever consumes the records runs on the
//    recorded time base. Paced at `rate` times real time, or as fast as possible (the consumer
//    is called synchronously: back-pressure, nothing is dropped).
//  - DecisionReplayer rebuilds the planner from the manifest's configuration (the cell file
//    text verbatim, the model hash) and re-runs each recorded decision's search: the recorded
//    root (re-rooted on the recorded observation and executing action as rhpd did), priors,
//    seed, and exactly the recorded completed roll-out set. An anytime search under a time
//    budget does not do the same work twice; a replay runs exactly the recorded work, as a
//    count-limited search (planner.h: bit-identical for any thread count and batch mode).
//    The decision's recorded result fields are compared with, never used as, inputs. The model
//    is planner_model_task's (planner_decision_source.h), as rhpd's: Worlds built at one pose,
//    so a decision replays alone, without the requests before it.
//  - PerceptionReplayer perceives the recorded camera frames again and compares them with the
//    recorded perception; CanopenReplay decodes the CAN log as the master does; CanOutput puts
//    its frames back on a bus.
//
// Errors: a session that cannot be read (a damaged record, a decision record without the
// fields a replay needs) throws recording::SessionError naming the file and byte offset; a bad
// option value throws ReplayOptionError naming the option, the value and what is allowed.

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rhp/app/playback_control.h"
#include "rhp/hal/can/bus.h"
#include "rhp/hal/can/can_log.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/lockfree/clock.h"
#include "rhp/recording/session_reader.h"
#include "rhp/sim/action.h"
#include "rhp/sim/planner.h"
#include "rhp/sim/real_to_sim.h"

namespace rhp::app {

struct PlaybackRecord {
  recording::Stream stream = recording::Stream::kScene;
  recording::Record record;  ///< stamp_ns on the runtime clock, also for a CAN frame
  std::string file;          ///< the stream's file, or the CAN log's
  bool is_can = false;       ///< a CAN log line: `can` holds it (record has only its stamp)
  hal::can::CanLogEntry can;
};

/// CAN identifiers to play: "0x181,0x700-0x77f" (hex with 0x, or decimal; ranges inclusive).
struct CanIdFilter {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;  ///< empty: every identifier
  [[nodiscard]] bool accepts(std::uint32_t id) const noexcept;
};
/// Throws ReplayOptionError naming the item that is not an identifier or range.
[[nodiscard]] CanIdFilter parse_can_ids(const std::string& text);
/// "vcan0=can0,demo=loop:bench": recorded interface -> output interface. Throws
/// ReplayOptionError naming a malformed item.
[[nodiscard]] std::map<std::string, std::string> parse_interface_map(const std::string& text);

/// A bad option value or combination (`rhp replay` exits 2).
class ReplayOptionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// What a replay changes in each decision's search; empty: the recorded search.
struct ReplaySearchChange {
  /// A count-limited search of exactly this many roll-outs (0: the fallback sample).
  std::optional<int> rollouts;
  /// An anytime search of this many ms on the monotonic clock (not reproducible).
  std::optional<double> budget_ms;
  /// "scripted", or a model file whose hash must be the manifest's model_hash; empty: the
  /// heuristic the recorded cell file names.
  std::string heuristic;
  /// A model file used whatever its hash (an explicit override of the recorded model).
  std::string model;
};

/// A roll-out of a last wave the stop cut short (the recording's `last_wave`).
struct KeptRollout {
  int index = 0;
  int actions = 0;  ///< actions simulated (a truncated roll-out's depth)
  bool truncated = false;
};

/// One decision record's replay inputs and recorded outcome (docs/session-format.md).
struct RecordedDecision {
  std::string file;          ///< the decision stream's file, for messages
  std::uint64_t offset = 0;  ///< the record's byte offset in it
  std::int64_t stamp_ns = 0;
  std::uint64_t request_id = 0;
  std::uint64_t seed = 0;
  int actions_taken = 0;
  sim::SceneState root;  ///< the request's root scene
  bool rerooted = false;
  sim::SceneState observed_start;  ///< rerooted: the observation at the executing action's start
  sim::Action executing;           ///< rerooted: the action simulated from observed_start
  std::vector<sim::ObjectPrior> priors;
  /// The roll-out set: waves run to their end, then the kept roll-outs of a last wave cut
  /// short. No full_waves (a recording without the set): the completed count is all there is.
  std::optional<int> full_waves;
  bool last_wave_cut = false;    ///< the stop cut the last wave short
  bool last_wave_known = false;  ///< ... and the recording lists what it kept
  std::vector<KeptRollout> last_wave;
  // The recorded result: compared with, never an input.
  sim::Action action;
  double value = 0.0;
  bool fallback = false;
  int rollouts = 0;  ///< completed roll-outs: the work a replay re-runs
  int rollouts_truncated = 0;
  int waves = 0;
  std::string stop;
};

/// Parses a decision record's payload. Throws recording::SessionError "<file>: offset N: ..."
/// naming the missing or malformed field.
[[nodiscard]] RecordedDecision parse_decision_record(const std::string& payload,
                                                     const std::string& file, std::uint64_t offset,
                                                     std::int64_t stamp_ns);

/// One replayed decision against its record.
struct DecisionVerdict {
  std::uint64_t request_id = 0;
  std::int64_t stamp_ns = 0;
  bool identical = false;  ///< the same action and value, bit for bit
  sim::Action recorded_action;
  sim::Action replayed_action;
  double recorded_value = 0.0;
  double replayed_value = 0.0;
  int recorded_rollouts = 0;
  int replayed_rollouts = 0;
  bool replayed_fallback = false;
  /// The recorded roll-out set was re-run exactly (false: the search was changed, or the
  /// recording does not say which roll-outs a cut-short last wave kept).
  bool exact_work = false;
  double search_ms = 0.0;  ///< the replay's search, wall time
};

/// Replayed minus recorded action: translation (m), turn (rad, wrapped to [-pi, pi]), and
/// whether the jaw command differs.
struct ActionDifference {
  double translation_m = 0.0;
  double yaw_rad = 0.0;
  bool jaw = false;
};
[[nodiscard]] ActionDifference action_difference(const sim::Action& recorded,
                                                 const sim::Action& replayed);

/// An action's value at a decision's root, estimated by roll-outs that start with it.
struct ActionValue {
  double mean = 0.0;            ///< mean roll-out score (the planner's discounted return)
  double standard_error = 0.0;  ///< of the mean
  int rollouts = 0;             ///< roll-outs that ran to their end (0: no estimate)
};

class DecisionReplayer {
 public:
  /// Builds the planner as the manifest's cell file configures it, with `change` applied.
  /// Throws ReplayOptionError for a change it cannot apply (a model file whose hash is not
  /// the recorded one without `model`, a missing file, a bad value) and recording::SessionError
  /// for a manifest whose configuration cannot be used (naming the manifest).
  DecisionReplayer(const std::string& session_dir, const recording::Manifest& manifest,
                   const ReplaySearchChange& change);
  ~DecisionReplayer();
  DecisionReplayer(const DecisionReplayer&) = delete;
  DecisionReplayer& operator=(const DecisionReplayer&) = delete;

  /// Re-runs one decision's search. Decisions must come in recorded order: re-rooting runs in
  /// one World kept while the model is unchanged, as rhpd's planner service does. Throws
  /// recording::SessionError naming the record for a root the planner cannot model.
  [[nodiscard]] DecisionVerdict replay(const RecordedDecision& decision);

  /// The value of taking `action` at `decision`'s root (re-rooted as replay() does): the mean
  /// score of `rollouts` count-limited roll-outs that start with it and follow the heuristic's
  /// policy, seeded `seed` (sim::SearchRoot::first_action). A search's best score is biased up
  /// by the selection, more so the more roll-outs it ran; this estimate is not, so it compares
  /// the actions different budgets chose. The same seed for two actions gives both the same
  /// random numbers (a paired comparison). Throws ReplayOptionError for a count outside
  /// [1, planner max_rollouts], recording::SessionError as replay() does. Same order rule.
  [[nodiscard]] ActionValue evaluate_action(const RecordedDecision& decision,
                                            const sim::Action& action, int rollouts,
                                            std::uint64_t seed);

  /// replay() as a count-limited search of exactly `rollouts` roll-outs (0: the fallback
  /// sample), whatever this replayer's change says: what a search of another length would have
  /// chosen (rhp tune-budget SESSION). Same order rule and errors as replay().
  [[nodiscard]] DecisionVerdict replay_count(const RecordedDecision& decision, int rollouts);

  /// The recorded executive's timing and the planner's wave size, from the recorded cell file.
  struct RecordedTiming {
    std::int64_t lead_ns = 0;              ///< executive.lead_ms
    std::int64_t replan_budget_ns = 0;     ///< executive.replan_budget_ms
    std::int64_t min_budget_ns = 0;        ///< executive.min_budget_ms
    std::int64_t ask_ahead_budget_ns = 0;  ///< executive.ask_ahead_budget_ms (0: to the lead)
    int lanes = 0;                         ///< roll-outs per wave
    int max_rollouts = 0;                  ///< the planner's storage cap
  };
  [[nodiscard]] const RecordedTiming& recorded_timing() const noexcept { return timing_; }

  /// What decides, for the report: "scripted" or the model file and its hash.
  [[nodiscard]] const std::string& heuristic_description() const noexcept {
    return heuristic_description_;
  }
  /// Whether the search differs from the recorded one (a changed count, budget or heuristic).
  [[nodiscard]] bool search_changed() const noexcept { return search_changed_; }

 private:
  /// The decision's root in the planner's model (re-rooted as rhpd did), seeded `seed`.
  sim::SearchRoot model_root(const RecordedDecision& d, std::uint64_t seed, sim::Task& task,
                             sim::WorldSnapshot& snapshot);
  DecisionVerdict replay_with(const RecordedDecision& d, const ReplaySearchChange& change);
  struct State;
  std::unique_ptr<State> state_;
  std::string heuristic_description_;
  bool search_changed_ = false;
  RecordedTiming timing_;
};

/// Decisions replayed on `workers` threads at once, each with its own DecisionReplayer (one
/// planner, one thread each): a decision replays alone (its Worlds are built at its own root),
/// so the verdicts are those of one replayer, in any split. Each worker takes the next decision
/// of the shared queue, so it sees its decisions in recorded order, as DecisionReplayer needs.
/// Thread use: submit() and take() from one thread.
class DecisionReplayPool {
 public:
  /// Builds `workers` (>= 1) replayers; errors as DecisionReplayer's constructor.
  DecisionReplayPool(const std::string& session_dir, const recording::Manifest& manifest,
                     const ReplaySearchChange& change, int workers);
  ~DecisionReplayPool();  ///< abandons decisions not yet replayed and joins the workers
  DecisionReplayPool(const DecisionReplayPool&) = delete;
  DecisionReplayPool& operator=(const DecisionReplayPool&) = delete;

  /// Queues a decision; blocks while 2 x workers are queued or running (back-pressure: a fast
  /// playback waits, nothing is dropped). Rethrows a worker's error (see take()).
  void submit(RecordedDecision decision);
  /// The verdicts finished so far in submission order (a finished verdict waits behind an
  /// earlier one still running); `all`: waits until every submitted decision is finished.
  /// Rethrows the first error a worker met (recording::SessionError naming the record).
  [[nodiscard]] std::vector<DecisionVerdict> take(bool all);

  [[nodiscard]] int workers() const noexcept { return static_cast<int>(replayers_.size()); }
  /// The replayers' shared description (they are built alike).
  [[nodiscard]] const DecisionReplayer& replayer() const noexcept { return *replayers_.front(); }

 private:
  struct Shared;
  void work(DecisionReplayer& replayer);
  std::vector<std::unique_ptr<DecisionReplayer>> replayers_;
  std::unique_ptr<Shared> shared_;
  std::vector<std::thread> threads_;
};

/// Recorded camera frames through marker perception again, against the recorded perception.
/// rhpd perceived the raw frame and recorded it as JPEG; a replay perceives the JPEG, so
/// poses differ by what the encoding lost (and the calibration, which the replay measures
/// from the recorded JPEG frames of the empty table as rhpd did from the raw ones).
struct PerceptionReplayTotals {
  bool enabled = false;
  std::string disabled_reason;  ///< why frames are not re-perceived (e.g. no camera recorded)
  std::uint64_t frames = 0;     ///< frames perceived again and compared
  std::uint64_t trust_mismatches = 0;    ///< frames whose trustworthiness differs
  std::uint64_t object_mismatches = 0;   ///< objects accepted on one side only
  std::vector<double> position_diff_mm;  ///< per object seen on both sides
  std::vector<double> yaw_diff_rad;
  double calibration_rms_px = -1.0;           ///< the replay's calibration
  double recorded_calibration_rms_px = -1.0;  ///< rhpd's
};

class PerceptionReplayer {
 public:
  /// Reads how rhpd perceived (its perception_start event: the camera file verbatim, the
  /// calibration) and calibrates from the session's first frames as rhpd did. A session
  /// recorded without camera perception leaves it disabled, with the reason. Throws
  /// recording::SessionError for a damaged events or camera stream.
  PerceptionReplayer(const std::string& session_dir, const recording::Manifest& manifest);
  ~PerceptionReplayer();
  PerceptionReplayer(const PerceptionReplayer&) = delete;
  PerceptionReplayer& operator=(const PerceptionReplayer&) = delete;

  /// Every played record in order: task_start events set the registry, camera frames wait for
  /// their perception record (scene type 2), which is compared with the frame perceived again.
  /// Throws recording::SessionError naming the record for a payload it cannot use.
  void play(const PlaybackRecord& record);
  [[nodiscard]] const PerceptionReplayTotals& totals() const noexcept { return totals_; }
  /// Perceive only these frames (by sequence; `--frames acted`): the others are not even
  /// decoded. Calibration is unaffected (it reads its own frames).
  void set_only_frames(std::set<std::uint64_t> sequences);

 private:
  void compare(const hal::camera::Frame& frame, const nlohmann::json& recorded,
               const std::string& where);
  struct State;
  std::unique_ptr<State> state_;
  PerceptionReplayTotals totals_;
};

/// The camera frames the daemon acted on: each executed action's frame (stage records'
/// stamps.frame in the decision stream). Throws recording::SessionError for a damaged record.
[[nodiscard]] std::set<std::uint64_t> acted_frames(const std::string& session_dir,
                                                   const recording::Manifest& manifest);

/// Which records to play, and how fast.
struct PlaybackOptions {
  std::set<recording::Stream> streams;  ///< empty: every stream (unless can_only)
  bool can_only = false;                ///< no record stream, only the CAN log
  bool can = true;                      ///< the CAN log's frames (the manifest's can_log)
  CanIdFilter can_ids;
  [[nodiscard]] bool plays(recording::Stream stream) const {
    return !can_only && (streams.empty() || streams.count(stream) > 0);
  }
  double start_s = 0.0;  ///< seconds after the manifest's start
  double end_s = std::numeric_limits<double>::infinity();
  /// Multiple of real time (1: recorded pace); 0: as fast as possible.
  double rate = 0.0;
};

/// Parses "scene,decision,camera,can" (stream names of format.h; "can" the CAN log) into
/// `options` (streams and can). Throws ReplayOptionError naming an unknown name and the known
/// ones.
void parse_stream_list(const std::string& text, PlaybackOptions& options);

/// The session's chosen streams, merged by stamp (ties: format.h's stream order), one record at
/// a time (one read ahead per stream: a long camera stream is never held in memory).
class SessionPlayback {
 public:
  /// Opens the streams; throws recording::SessionError naming a file that cannot be opened.
  /// `clock` is set to each played record's stamp and must outlive this object.
  SessionPlayback(const std::string& session_dir, const recording::Manifest& manifest,
                  const PlaybackOptions& options, lockfree::ManualClock& clock);
  ~SessionPlayback();
  SessionPlayback(const SessionPlayback&) = delete;
  SessionPlayback& operator=(const SessionPlayback&) = delete;

  /// The next record within [start, end] of the chosen streams: sets the clock to its stamp
  /// and, when paced, waits until its time has come at `rate`. False at the end. Throws
  /// recording::SessionError (file and offset) on a damaged record; a torn tail ends its
  /// stream and is listed in torn_tails().
  [[nodiscard]] bool next(PlaybackRecord& out);

  /// Stamps of the first and last records played (runtime clock, ns); 0 before any.
  [[nodiscard]] std::int64_t first_stamp_ns() const noexcept { return first_stamp_ns_; }
  [[nodiscard]] std::int64_t last_stamp_ns() const noexcept { return last_stamp_ns_; }
  [[nodiscard]] const std::vector<std::string>& torn_tails() const noexcept { return torn_; }

  /// Pause, step and quit (`--pause`): next() asks `control` before each record; a quit ends
  /// the playback as its end would. Null: no control. `control` must outlive this object.
  void set_control(PlaybackControl* control) noexcept { control_ = control; }
  /// Whether the record next() returned last was a step (played while paused).
  [[nodiscard]] bool last_was_step() const noexcept { return last_was_step_; }

 private:
  struct Source;
  bool refill(Source& source);
  void open_can_log(const std::string& path);
  /// Reads the CAN log up to its next frame within the window and filter (into can_ahead_).
  bool refill_can();

  std::vector<std::unique_ptr<Source>> sources_;
  PlaybackOptions options_;
  lockfree::ManualClock& clock_;
  std::int64_t window_start_ns_ = 0;
  std::int64_t window_end_ns_ = 0;
  std::int64_t first_stamp_ns_ = 0;
  std::int64_t last_stamp_ns_ = 0;
  bool started_ = false;
  std::int64_t wall_start_ns_ = 0;
  std::vector<std::string> torn_;
  PlaybackControl* control_ = nullptr;
  bool last_was_step_ = false;
  // The CAN log, read a line at a time as it plays (one frame ahead, stamps moved to the
  // runtime clock): a long session's log is never held in memory.
  std::unique_ptr<hal::can::CanLogReader> can_in_;
  std::int64_t can_wall_minus_clock_ns_ = 0;
  bool can_has_ahead_ = false;
  hal::can::CanLogEntry can_ahead_;
  std::string can_file_;
};

/// Recorded CAN frames back onto buses (`--can-out`): each recorded interface onto the mapped
/// one, or onto `default_iface`; buses open on first use (hal::can::open_bus: "loop:<name>" is
/// the in-process loopback, anything else SocketCAN).
class CanOutput {
 public:
  CanOutput(std::string default_iface, std::map<std::string, std::string> map);
  ~CanOutput();
  /// Sends one frame; a bus that cannot be opened throws hal::can::CanError naming it.
  void send(const hal::can::CanLogEntry& entry);
  [[nodiscard]] std::uint64_t sent() const noexcept { return sent_; }
  [[nodiscard]] std::uint64_t failed() const noexcept { return failed_; }

 private:
  std::string default_iface_;
  std::map<std::string, std::string> map_;
  std::map<std::string, std::unique_ptr<hal::can::CanBus>> buses_;  ///< by recorded name
  std::uint64_t sent_ = 0;
  std::uint64_t failed_ = 0;
};

/// The drives as the master decodes them from the recorded frames (TPDO1 statusword: CiA 402
/// state; heartbeats: NMT state; EMCY), compared with the recorded telemetry's all_enabled.
struct DriveReplay {
  int node = 0;
  std::uint64_t tpdos = 0;
  std::uint64_t heartbeats = 0;
  std::uint64_t emcys = 0;
  hal::canopen::Cia402State state = hal::canopen::Cia402State::kUnknown;
  std::string nmt = "unknown";
  /// Each change of the CiA 402 state: runtime ns, state.
  std::vector<std::pair<std::int64_t, hal::canopen::Cia402State>> transitions;
};

class CanopenReplay {
 public:
  void frame(const hal::can::CanLogEntry& entry, std::int64_t runtime_ns);
  /// One telemetry record: its all_enabled against every decoded drive in operation enabled.
  void telemetry(const std::string& payload);
  [[nodiscard]] const std::map<int, DriveReplay>& drives() const noexcept { return drives_; }
  [[nodiscard]] std::uint64_t frames() const noexcept { return frames_; }
  [[nodiscard]] std::uint64_t telemetry_compared() const noexcept { return compared_; }
  [[nodiscard]] std::uint64_t telemetry_agreed() const noexcept { return agreed_; }

 private:
  std::map<int, DriveReplay> drives_;
  std::uint64_t frames_ = 0;
  std::uint64_t compared_ = 0;
  std::uint64_t agreed_ = 0;
};

}  // namespace rhp::app
