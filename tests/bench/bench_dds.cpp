// SceneState latency over DDS on loopback: from CellBridge::publish_scene in this process to the
// sample taken and converted back to scene::SceneState by a subscriber in ANOTHER process (this
// binary re-run with --subscriber). Both processes stamp on CLOCK_MONOTONIC (the runtime clock,
// shared by all processes of a host), so the difference is the one-way latency.
//
// The subscriber takes in one of two ways, both measured: from a thread blocked in a waitset
// (what `rhp dds echo` and CellBridge::wait_for_command do; one thread hand-off more) and in a
// data-available listener (Cyclone's receive thread calls it, as ddsperf's default pong does).
//
// Baseline, side by side in the same run: Cyclone's own `ddsperf` ping/pong (two processes, the
// same loopback configuration, the same rate and about the same payload size), which reports
// round-trip times per second; its one-way figure is taken as half the round trip. Rounds
// alternate ours (waitset, listener) and ddsperf, never concurrently; medians over rounds are
// reported.
//
//   build/bin/bench_dds [--rounds 3] [--samples 1000] [--rate 500] [--objects 5]
//                       [--domain 201] [--fifo PRIORITY] [--json FILE]
// --fifo: run this process under SCHED_FIFO at PRIORITY (1..99, below the control loop's); the
// subscriber processes, ddsperf and every thread Cyclone starts inherit it, so ours and the
// baseline are measured alike. Without it, both run at normal priority and the tails show the
// host's load.
// Goal: p99 of ours (waitset) <= 1 ms.
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rhp/hal/dds/cell_bridge.h"
#include "rhp/lockfree/clock.h"

namespace {

using rhp::hal::dds::CellBridge;
using rhp::hal::dds::DdsSettings;
using rhp::hal::dds::Participant;
using rhp::hal::dds::SceneSample;
using rhp::hal::dds::Subscription;
using rhp::hal::dds::TopicKind;
using rhp::lockfree::monotonic_now_ns;

struct Options {
  int rounds = 3;
  int samples = 1000;
  int warmup = 50;
  double rate_hz = 500.0;
  int objects = 5;
  int domain = 201;
  std::string json_path;
  bool subscriber = false;
  bool listener = false;  ///< subscriber: take in a data-available listener, not a waitset
  int fifo_priority = 0;  ///< 0: normal scheduling
};

DdsSettings loopback(int domain) {
  DdsSettings settings;
  settings.domain_id = domain;
  settings.cell_id = "bench";
  return settings;
}

double percentile_us(std::vector<double> values_us, double q) {
  if (values_us.empty()) return 0.0;
  std::sort(values_us.begin(), values_us.end());
  const auto index = static_cast<std::size_t>(q * static_cast<double>(values_us.size() - 1) + 0.5);
  return values_us[std::min(index, values_us.size() - 1)];
}

double median(std::vector<double> values) {
  return percentile_us(std::move(values), 0.5);
}

/// Subscriber process: prints "ready" once matched, then, after the publisher's samples, one
/// latency (ns) per line of every sample past the warm-up, then "done".
int run_subscriber(const Options& options) {
  Participant participant(loopback(options.domain));
  Subscription<SceneSample> scenes(participant);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (scenes.reader().matched_writers() == 0) {
    if (std::chrono::steady_clock::now() > give_up) return 1;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::printf("ready\n");
  std::fflush(stdout);
  std::vector<std::int64_t> latencies_ns;
  latencies_ns.reserve(static_cast<std::size_t>(options.samples));
  const auto last = static_cast<std::uint64_t>(options.warmup + options.samples);
  if (options.listener) {
    struct Context {
      const Subscription<SceneSample>* scenes;
      std::vector<std::int64_t>* latencies_ns;
      std::uint64_t warmup;
      std::atomic<std::uint64_t> newest{0};
    } context{&scenes, &latencies_ns, static_cast<std::uint64_t>(options.warmup)};
    dds_listener_t* listener = dds_create_listener(&context);
    dds_lset_data_available(listener, [](dds_entity_t, void* arg) {
      auto* c = static_cast<Context*>(arg);
      const auto taken = c->scenes->take();
      const std::int64_t now = monotonic_now_ns();
      for (const SceneSample& sample : taken.samples) {
        if (sample.sequence > c->warmup) c->latencies_ns->push_back(now - sample.stamp_ns);
        if (sample.sequence > c->newest.load(std::memory_order_relaxed)) {
          c->newest.store(sample.sequence, std::memory_order_release);
        }
      }
    });
    if (dds_set_listener(scenes.reader().handle(), listener) < 0) return 1;
    dds_delete_listener(listener);
    std::uint64_t seen = 0;
    auto idle_since = std::chrono::steady_clock::now();
    while (context.newest.load(std::memory_order_acquire) < last &&
           std::chrono::steady_clock::now() - idle_since < std::chrono::seconds(3)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      const std::uint64_t newest = context.newest.load(std::memory_order_acquire);
      if (newest != seen) {
        seen = newest;
        idle_since = std::chrono::steady_clock::now();
      }
    }
    // No callback runs after this returns: the latencies are ours alone from here.
    (void)dds_set_listener(scenes.reader().handle(), nullptr);
    for (std::int64_t ns : latencies_ns) std::printf("%lld\n", static_cast<long long>(ns));
    std::printf("done\n");
    return 0;
  }
  std::uint64_t newest = 0;
  auto idle_since = std::chrono::steady_clock::now();
  while (newest < last) {
    if (!scenes.wait(100'000'000)) {
      if (std::chrono::steady_clock::now() - idle_since > std::chrono::seconds(3)) break;
      continue;
    }
    const auto taken = scenes.take();
    const std::int64_t now = monotonic_now_ns();
    idle_since = std::chrono::steady_clock::now();
    for (const SceneSample& sample : taken.samples) {
      newest = std::max(newest, sample.sequence);
      if (sample.sequence > static_cast<std::uint64_t>(options.warmup)) {
        latencies_ns.push_back(now - sample.stamp_ns);
      }
    }
  }
  for (std::int64_t ns : latencies_ns) std::printf("%lld\n", static_cast<long long>(ns));
  std::printf("done\n");
  return 0;
}

rhp::scene::SceneState bench_scene(int objects) {
  rhp::scene::SceneState scene;
  for (int i = 0; i < objects; ++i) {
    rhp::scene::SceneObject object;
    object.shape = i % 2 ? rhp::scene::ShapeKind::kCylinder : rhp::scene::ShapeKind::kBox;
    object.size_x = object.size_y = 0.04;
    object.height = 0.05;
    object.x = -0.2 + 0.1 * i;
    object.z = 0.025;
    object.is_target = i == 0;
    object.id = i;
    scene.objects.push_back(object);
  }
  return scene;
}

struct RoundResult {
  std::vector<double> latencies_us;
  std::size_t published = 0;
};

RoundResult run_ours(const Options& options, const std::string& self, bool listener) {
  const std::string command = "'" + self + "' --subscriber --domain " +
                              std::to_string(options.domain) + " --samples " +
                              std::to_string(options.samples) + " --warmup " +
                              std::to_string(options.warmup) + (listener ? " --listener" : "");
  FILE* child = ::popen(command.c_str(), "r");
  if (child == nullptr) throw std::runtime_error("cannot start " + command);
  RoundResult result;
  {
    CellBridge bridge(loopback(options.domain));
    char line[64];
    if (std::fgets(line, sizeof line, child) == nullptr || std::strcmp(line, "ready\n") != 0) {
      ::pclose(child);
      throw std::runtime_error("the subscriber process did not match the publisher");
    }
    while (bridge.matched_readers(TopicKind::kScene) == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const rhp::scene::SceneState scene = bench_scene(options.objects);
    const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / options.rate_hz));
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < options.warmup + options.samples; ++i) {
      next += period;
      std::this_thread::sleep_until(next);
      const rhp::hal::dds::DdsResult r = bridge.publish_scene(monotonic_now_ns(), scene);
      if (!r.ok()) throw std::runtime_error(r.message);
      ++result.published;
    }
    char value[64];
    while (std::fgets(value, sizeof value, child) != nullptr) {
      if (std::strcmp(value, "done\n") == 0) break;
      result.latencies_us.push_back(std::strtod(value, nullptr) / 1000.0);
    }
  }
  ::pclose(child);
  result.published -= static_cast<std::size_t>(options.warmup);
  return result;
}

struct DdsperfResult {
  std::vector<double> rtt_p50_us;  ///< one per reported second
  std::vector<double> rtt_p99_us;
  long long roundtrips = 0;
};

/// The value after `label` in a ddsperf statistics line ("... 50% 39.490us 90% ..."), in µs.
double field_us(const std::string& line, const std::string& label) {
  const auto at = line.find(" " + label + " ");
  if (at == std::string::npos) return -1.0;
  return std::strtod(line.c_str() + at + label.size() + 2, nullptr);
}

DdsperfResult run_ddsperf(const Options& options, int payload_bytes) {
  const int domain = options.domain + 1;
  const int seconds = std::max(2, static_cast<int>(options.samples / options.rate_hz + 1.5));
  ::setenv("CYCLONEDDS_URI", rhp::hal::dds::cyclone_xml(loopback(domain)).c_str(), 1);
  const std::string pong = "ddsperf -i " + std::to_string(domain) + " -D " +
                           std::to_string(seconds + 3) + " pong > /dev/null 2>&1";
  FILE* pong_process = ::popen(pong.c_str(), "r");
  if (pong_process == nullptr) throw std::runtime_error("cannot start " + pong);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::string ping = "ddsperf -i " + std::to_string(domain) + " -D " +
                           std::to_string(seconds + 1) + " ping " +
                           std::to_string(static_cast<int>(options.rate_hz)) + "Hz size " +
                           std::to_string(payload_bytes) + " 2>&1";
  FILE* ping_process = ::popen(ping.c_str(), "r");
  if (ping_process == nullptr) throw std::runtime_error("cannot start " + ping);
  DdsperfResult result;
  char buffer[512];
  bool first = true;
  while (std::fgets(buffer, sizeof buffer, ping_process) != nullptr) {
    const std::string line(buffer);
    const double p50 = field_us(line, "50%");
    const double p99 = field_us(line, "99%");
    if (p50 < 0.0 || p99 < 0.0) continue;
    if (first) {  // the first second includes discovery and the first round trips
      first = false;
      continue;
    }
    result.rtt_p50_us.push_back(p50);
    result.rtt_p99_us.push_back(p99);
    const auto cnt = line.find(" cnt ");
    if (cnt != std::string::npos) result.roundtrips += std::atoll(line.c_str() + cnt + 5);
  }
  ::pclose(ping_process);
  ::pclose(pong_process);
  ::unsetenv("CYCLONEDDS_URI");
  return result;
}

Options parse(int argc, char** argv) {
  Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--rounds")
      options.rounds = std::stoi(value());
    else if (arg == "--samples")
      options.samples = std::stoi(value());
    else if (arg == "--warmup")
      options.warmup = std::stoi(value());
    else if (arg == "--rate")
      options.rate_hz = std::stod(value());
    else if (arg == "--objects")
      options.objects = std::stoi(value());
    else if (arg == "--domain")
      options.domain = std::stoi(value());
    else if (arg == "--json")
      options.json_path = value();
    else if (arg == "--subscriber")
      options.subscriber = true;
    else if (arg == "--listener")
      options.listener = true;
    else if (arg == "--fifo")
      options.fifo_priority = std::stoi(value());
    else
      throw std::invalid_argument("unknown option " + arg);
  }
  if (options.rounds < 1 || options.samples < 10 || options.rate_hz <= 0.0 ||
      options.rate_hz > 10000.0 || options.objects < 1 || options.objects > 64 ||
      options.domain < 0 || options.domain > 229 || options.warmup < 0 ||
      options.fifo_priority < 0 || options.fifo_priority > 99) {
    throw std::invalid_argument(
        "out of range: rounds >= 1, samples >= 10, rate in (0, 10000] Hz, objects 1..64, "
        "domain 0..229, warmup >= 0, fifo 0..99");
  }
  return options;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    options = parse(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "bench_dds: " << e.what() << "\n";
    return 2;
  }
  if (options.subscriber) return run_subscriber(options);
  if (options.fifo_priority > 0) {
    sched_param param{};
    param.sched_priority = options.fifo_priority;
    if (::sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
      std::cerr << "bench_dds: sched_setscheduler(SCHED_FIFO, " << options.fifo_priority
                << "): " << std::strerror(errno) << "\n";
      return 1;
    }
  }

  char self[4096];
  const ssize_t length = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (length <= 0) return 1;
  self[length] = '\0';
  // Approximate CDR size of one SceneState: the key and header (80 B), the scene's scalars
  // (~110 B) and ~72 B per object; ddsperf's payload is set to the same size.
  const int payload_bytes = 190 + 72 * options.objects;

  nlohmann::json rounds = nlohmann::json::array();
  std::vector<double> pooled, wait_p50, wait_p99, listen_p50, listen_p99, base_p50, base_p99;
  try {
    for (int round = 0; round < options.rounds; ++round) {
      const RoundResult waitset = run_ours(options, self, false);
      const RoundResult listener = run_ours(options, self, true);
      const DdsperfResult base = run_ddsperf(options, payload_bytes);
      wait_p50.push_back(percentile_us(waitset.latencies_us, 0.5));
      wait_p99.push_back(percentile_us(waitset.latencies_us, 0.99));
      listen_p50.push_back(percentile_us(listener.latencies_us, 0.5));
      listen_p99.push_back(percentile_us(listener.latencies_us, 0.99));
      base_p50.push_back(median(base.rtt_p50_us));
      base_p99.push_back(median(base.rtt_p99_us));
      pooled.insert(pooled.end(), waitset.latencies_us.begin(), waitset.latencies_us.end());
      rounds.push_back({{"scene_published", waitset.published},
                        {"scene_received_waitset", waitset.latencies_us.size()},
                        {"scene_waitset_p50_us", wait_p50.back()},
                        {"scene_waitset_p99_us", wait_p99.back()},
                        {"scene_waitset_max_us", percentile_us(waitset.latencies_us, 1.0)},
                        {"scene_received_listener", listener.latencies_us.size()},
                        {"scene_listener_p50_us", listen_p50.back()},
                        {"scene_listener_p99_us", listen_p99.back()},
                        {"ddsperf_roundtrips", base.roundtrips},
                        {"ddsperf_rtt_p50_us", base_p50.back()},
                        {"ddsperf_rtt_p99_us", base_p99.back()}});
      std::printf(
          "round %d: SceneState one-way waitset p50 %.1f p99 %.1f us (%zu of %zu) | listener p50 "
          "%.1f p99 %.1f us (%zu of %zu) | ddsperf rtt p50 %.1f p99 %.1f us\n",
          round + 1, wait_p50.back(), wait_p99.back(), waitset.latencies_us.size(),
          waitset.published, listen_p50.back(), listen_p99.back(), listener.latencies_us.size(),
          listener.published, base_p50.back(), base_p99.back());
    }
  } catch (const std::exception& e) {
    std::cerr << "bench_dds: " << e.what() << "\n";
    return 1;
  }
  const double p50 = median(wait_p50);
  const double p99 = median(wait_p99);
  const double listener50 = median(listen_p50);
  const double listener99 = median(listen_p99);
  const double rtt50 = median(base_p50);
  const double rtt99 = median(base_p99);
  std::printf(
      "median of %d rounds: SceneState one-way waitset p50 %.1f us, p99 %.1f us (goal <= 1000 "
      "us: %s); listener p50 %.1f us, p99 %.1f us; ddsperf ping/pong rtt p50 %.1f us, p99 %.1f "
      "us (one-way ~ %.1f / %.1f us); p50 ratio to ddsperf one-way: waitset %.2f, listener "
      "%.2f\n",
      options.rounds, p50, p99, p99 <= 1000.0 ? "met" : "MISSED", listener50, listener99, rtt50,
      rtt99, rtt50 / 2, rtt99 / 2, rtt50 > 0 ? p50 / (rtt50 / 2) : 0.0,
      rtt50 > 0 ? listener50 / (rtt50 / 2) : 0.0);
  if (!options.json_path.empty()) {
    nlohmann::json out = {{"benchmark", "dds_scene_latency"},
                          {"settings",
                           {{"rounds", options.rounds},
                            {"samples_per_round", options.samples},
                            {"rate_hz", options.rate_hz},
                            {"objects", options.objects},
                            {"fifo_priority", options.fifo_priority},
                            {"payload_bytes_ddsperf", payload_bytes}}},
                          {"rounds", rounds},
                          {"scene_waitset_p50_us_median", p50},
                          {"scene_waitset_p99_us_median", p99},
                          {"scene_waitset_p99_us_pooled", percentile_us(pooled, 0.99)},
                          {"scene_listener_p50_us_median", listener50},
                          {"scene_listener_p99_us_median", listener99},
                          {"ddsperf_rtt_p50_us_median", rtt50},
                          {"ddsperf_rtt_p99_us_median", rtt99},
                          {"goal_p99_us", 1000.0},
                          {"goal_met", p99 <= 1000.0}};
    std::ofstream(options.json_path) << out.dump(2) << "\n";
  }
  return 0;
}
