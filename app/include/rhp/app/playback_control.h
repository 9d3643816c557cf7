#pragma once
// Pausing and stepping a replay (`rhp replay --pause`), as a user of rosbag2's player expects.
//
// Commands come from a file descriptor (standard input), read on a thread of their own:
//  - on a terminal, single keys without Enter: space pauses or resumes, `s` plays the next
//    record and pauses again, `q` quits;
//  - otherwise one command per line: `pause`, `resume`, `toggle`, `step [N]` (the next N
//    records, default 1), `quit`; a blank line is ignored, anything else is reported on
//    standard error and ignored. Lines run in order: the line after a step is read once the
//    step's records have been played (or the replay resumed, quit or ended).
// The end of the input resumes a paused replay (nobody is left to resume it) and ends the
// commands. While paused, the replay's virtual clock stands still and so does its pacing: the
// records after a pause keep their recorded spacing.
//
// Thread-safety: every member may be called from any thread.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace rhp::app {

class PlaybackControl {
 public:
  /// Parses one line command; false (and `error` says why) for one it does not know.
  bool apply_line(const std::string& line, std::string& error);
  /// One key of a terminal: ' ', 's', 'q' (others are ignored).
  void apply_key(char key);

  void pause();
  void resume();
  void step(std::uint64_t records);
  void quit();
  /// The input ended: resume and take no more commands.
  void input_ended();

  struct Turn {
    bool quit = false;           ///< stop playing
    bool stepped = false;        ///< this record is a step: play it now, not at its paced time
    std::int64_t waited_ns = 0;  ///< time spent paused (the pacing moves by it)
  };
  /// Called by the player before each record: returns at once when playing; while paused,
  /// blocks until resumed, a step credit is available (which it takes) or quit.
  Turn wait_turn();

  [[nodiscard]] bool paused() const;
  [[nodiscard]] bool quit_requested() const;

  /// Reads commands from `fd` on a thread until the input ends or stop_reading() (the
  /// destructor calls it). On a terminal, switches it to single keys without echo and restores
  /// it when done. `report` receives what the control says back (an unknown command, a pause).
  void start_reading(int fd, std::function<void(const std::string&)> report);
  void stop_reading();

  PlaybackControl() = default;
  ~PlaybackControl();
  PlaybackControl(const PlaybackControl&) = delete;
  PlaybackControl& operator=(const PlaybackControl&) = delete;

 private:
  void read_loop(int fd, bool terminal);
  void wait_steps_taken();

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool paused_ = false;
  bool quit_ = false;
  bool input_open_ = true;
  std::uint64_t step_credit_ = 0;
  std::function<void(const std::string&)> report_;
  std::thread reader_;
  std::atomic<bool> stop_reader_{false};
};

}  // namespace rhp::app
