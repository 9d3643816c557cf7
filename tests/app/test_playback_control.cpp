// Pausing and stepping a replay: the commands a person or a script types, the player's view of
// them (wait_turn), and the reader thread on a pipe as `rhp replay --pause` reads stdin.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>

#include "rhp/app/playback_control.h"

namespace rhp::app {
namespace {

using namespace std::chrono_literals;

/// A player thread taking turns as SessionPlayback::next does, counting the records it plays.
class Player {
 public:
  explicit Player(PlaybackControl& control, int records) : control_(control) {
    thread_ = std::thread([this, records] {
      for (int i = 0; i < records; ++i) {
        const PlaybackControl::Turn turn = control_.wait_turn();
        if (turn.quit) break;
        if (turn.stepped) ++stepped_;
        ++played_;
      }
      done_.store(true);
    });
  }
  ~Player() {
    if (thread_.joinable()) thread_.join();
  }
  [[nodiscard]] int played() const { return played_.load(); }
  [[nodiscard]] int stepped() const { return stepped_.load(); }
  [[nodiscard]] bool done() const { return done_.load(); }
  /// Waits up to 10 s for `n` records (a loaded machine is slow, a broken control never gets
  /// there).
  bool reaches(int n) const {
    for (int i = 0; i < 1000 && played_.load() < n && !done_.load(); ++i)
      std::this_thread::sleep_for(10ms);
    return played_.load() >= n;
  }
  void join() { thread_.join(); }

 private:
  PlaybackControl& control_;
  std::thread thread_;
  std::atomic<int> played_{0};
  std::atomic<int> stepped_{0};
  std::atomic<bool> done_{false};
};

TEST(PlaybackControl, LineCommandsAreParsedAndBadOnesNamed) {
  PlaybackControl control;
  std::string error;
  EXPECT_TRUE(control.apply_line("pause", error));
  EXPECT_TRUE(control.paused());
  EXPECT_TRUE(control.apply_line("  toggle ", error));
  EXPECT_FALSE(control.paused());
  EXPECT_TRUE(control.apply_line("", error));
  EXPECT_FALSE(control.apply_line("step zero", error));
  EXPECT_NE(error.find("step zero"), std::string::npos) << error;
  EXPECT_FALSE(control.apply_line("step 0", error));
  EXPECT_FALSE(control.apply_line("step -2", error));
  EXPECT_FALSE(control.apply_line("rewind", error));
  EXPECT_NE(error.find("rewind"), std::string::npos) << error;
  EXPECT_FALSE(control.paused()) << "a refused command changes nothing";
  EXPECT_TRUE(control.apply_line("step 3", error));
  EXPECT_TRUE(control.paused()) << "a step pauses after its records";
  EXPECT_FALSE(control.quit_requested());
  EXPECT_TRUE(control.apply_line("quit", error));
  EXPECT_TRUE(control.quit_requested());
}

TEST(PlaybackControl, PausedPlayerTakesExactlyTheStepsThenWaits) {
  PlaybackControl control;
  control.pause();
  Player player(control, 100);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(player.played(), 0) << "paused: nothing plays";
  control.step(2);
  ASSERT_TRUE(player.reaches(2));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(player.played(), 2) << "two steps, two records";
  EXPECT_EQ(player.stepped(), 2);
  control.resume();
  ASSERT_TRUE(player.reaches(100));
  player.join();
  EXPECT_EQ(player.stepped(), 2) << "resumed records are not steps";
}

TEST(PlaybackControl, QuitEndsAPausedPlayer) {
  PlaybackControl control;
  control.pause();
  Player player(control, 100);
  control.quit();
  player.join();
  EXPECT_EQ(player.played(), 0);
}

TEST(PlaybackControl, ScriptedLinesOnAPipeRunInOrderAndTheEndResumes) {
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  PlaybackControl control;
  control.pause();
  std::atomic<int> reports{0};
  control.start_reading(fds[0], [&](const std::string&) { ++reports; });
  Player player(control, 50);
  // "quit" right behind "step 3" must wait for the three steps: scripts run in order.
  const std::string script = "step 3\nbogus\nstep 2\n";
  ASSERT_EQ(write(fds[1], script.data(), script.size()), static_cast<ssize_t>(script.size()));
  ASSERT_TRUE(player.reaches(5));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(player.played(), 5);
  EXPECT_EQ(reports.load(), 1) << "the unknown command is reported";
  close(fds[1]);  // the end of the input: nobody can resume, so the control does
  ASSERT_TRUE(player.reaches(50));
  player.join();
  control.stop_reading();
  close(fds[0]);
}

TEST(PlaybackControl, QuitOnAPipeAfterStepsStopsAfterThem) {
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  PlaybackControl control;
  control.pause();
  control.start_reading(fds[0], nullptr);
  Player player(control, 50);
  const std::string script = "step 4\nquit\n";
  ASSERT_EQ(write(fds[1], script.data(), script.size()), static_cast<ssize_t>(script.size()));
  player.join();
  EXPECT_EQ(player.played(), 4);
  close(fds[1]);
  control.stop_reading();
  close(fds[0]);
}

}  // namespace
}  // namespace rhp::app
