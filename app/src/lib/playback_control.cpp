#include "rhp/app/playback_control.h"

#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <sstream>

namespace rhp::app {

bool PlaybackControl::apply_line(const std::string& line, std::string& error) {
  std::istringstream words(line);
  std::string command;
  if (!(words >> command)) return true;  // a blank line
  if (command == "pause") {
    pause();
  } else if (command == "resume") {
    resume();
  } else if (command == "toggle") {
    if (paused())
      resume();
    else
      pause();
  } else if (command == "step") {
    std::uint64_t records = 1;
    std::string count;
    if (words >> count) {
      std::size_t used = 0;
      unsigned long long parsed = 0;
      try {
        parsed = std::stoull(count, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != count.size() || parsed == 0 || count[0] == '-') {
        error = "step " + count + ": the count must be a whole number of records, at least 1";
        return false;
      }
      records = parsed;
    }
    step(records);
  } else if (command == "quit") {
    quit();
  } else {
    error = "unknown command '" + command + "' (pause, resume, toggle, step [N], quit)";
    return false;
  }
  return true;
}

void PlaybackControl::apply_key(char key) {
  switch (key) {
    case ' ':
      if (paused())
        resume();
      else
        pause();
      break;
    case 's':
      step(1);
      break;
    case 'q':
      quit();
      break;
    default:
      break;
  }
}

void PlaybackControl::pause() {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (input_open_) paused_ = true;  // with no input left, nobody could resume
}

void PlaybackControl::resume() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    paused_ = false;
    step_credit_ = 0;
  }
  changed_.notify_all();
}

void PlaybackControl::step(std::uint64_t records) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    paused_ = true;
    step_credit_ += records;
  }
  changed_.notify_all();
}

void PlaybackControl::quit() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    quit_ = true;
  }
  changed_.notify_all();
}

void PlaybackControl::input_ended() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    input_open_ = false;
    paused_ = false;
  }
  changed_.notify_all();
}

PlaybackControl::Turn PlaybackControl::wait_turn() {
  Turn turn;
  std::unique_lock<std::mutex> lock(mutex_);
  if (!paused_ || quit_) {
    turn.quit = quit_;
    return turn;
  }
  const auto start = std::chrono::steady_clock::now();
  changed_.wait(lock, [&] { return !paused_ || quit_ || step_credit_ > 0; });
  turn.quit = quit_;
  if (paused_ && !quit_) {
    --step_credit_;
    turn.stepped = true;
  }
  turn.waited_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start)
          .count();
  lock.unlock();
  changed_.notify_all();  // a reader may wait for its steps to be taken
  return turn;
}

bool PlaybackControl::paused() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return paused_;
}

bool PlaybackControl::quit_requested() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return quit_;
}

void PlaybackControl::start_reading(int fd, std::function<void(const std::string&)> report) {
  stop_reading();
  report_ = std::move(report);
  stop_reader_.store(false);
  const bool terminal = isatty(fd) == 1;
  reader_ = std::thread([this, fd, terminal] { read_loop(fd, terminal); });
}

void PlaybackControl::stop_reading() {
  stop_reader_.store(true);
  if (reader_.joinable()) reader_.join();
}

PlaybackControl::~PlaybackControl() {
  stop_reading();
}

void PlaybackControl::wait_steps_taken() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (step_credit_ > 0 && paused_ && !quit_ && !stop_reader_.load())
    changed_.wait_for(lock, std::chrono::milliseconds(100));
}

void PlaybackControl::read_loop(int fd, bool terminal) {
  termios saved{};
  const bool raw = terminal && tcgetattr(fd, &saved) == 0;
  if (raw) {
    termios keys = saved;
    keys.c_lflag &= ~static_cast<tcflag_t>(ICANON | ECHO);
    keys.c_cc[VMIN] = 1;
    keys.c_cc[VTIME] = 0;
    (void)tcsetattr(fd, TCSANOW, &keys);
  }
  std::string pending;
  bool ended = false;
  while (!stop_reader_.load() && !ended) {
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, 100);  // wakes to see stop_reader_
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) {
      ended = true;
      break;
    }
    if (ready == 0) continue;
    char buffer[256];
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n <= 0) {
      ended = true;
      break;
    }
    for (ssize_t i = 0; i < n; ++i) {
      const char c = buffer[i];
      if (raw) {
        apply_key(c);
        if (report_ && c == ' ') report_(paused() ? "paused" : "playing");
        continue;
      }
      if (c != '\n') {
        pending.push_back(c);
        continue;
      }
      std::string error;
      if (!apply_line(pending, error) && report_) report_(error);
      pending.clear();
      // Scripted commands run in order: the next one waits until these steps are played.
      wait_steps_taken();
    }
  }
  if (ended) {
    std::string error;
    if (!pending.empty() && !apply_line(pending, error) && report_) report_(error);
    input_ended();
  }
  if (raw) (void)tcsetattr(fd, TCSANOW, &saved);
}

}  // namespace rhp::app
