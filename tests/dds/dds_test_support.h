#pragma once
// Helpers of the DDS integration tests: settings on loopback with a given domain, and bounded
// waiting for discovery and samples.
#include <chrono>
#include <functional>
#include <thread>

#include "rhp/hal/dds/conversion.h"
#include "rhp/hal/dds/dds_config.h"

namespace rhp::hal::dds::testing {

/// Loopback settings on `domain_id`: each test case uses its own domain so that cases (and test
/// binaries run in parallel) never see each other's participants.
inline DdsSettings loopback_settings(int domain_id, const std::string& cell_id = "cell-1") {
  DdsSettings settings;
  settings.domain_id = domain_id;
  settings.cell_id = cell_id;
  settings.network_interface = "lo";
  settings.peers = {"127.0.0.1"};
  return settings;
}

/// Polls `done` every millisecond until it holds or `timeout` passes; returns its last value.
inline bool wait_until(const std::function<bool()>& done,
                       std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

/// Takes from `subscription` until `count` samples arrived or `timeout` passed.
template <class Sample>
std::vector<Sample> take_at_least(const Subscription<Sample>& subscription, std::size_t count,
                                  std::chrono::milliseconds timeout) {
  std::vector<Sample> samples;
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (samples.size() < count && std::chrono::steady_clock::now() < end) {
    (void)subscription.wait(10'000'000);
    Taken<Sample> taken = subscription.take();
    for (auto& s : taken.samples) samples.push_back(std::move(s));
  }
  return samples;
}

}  // namespace rhp::hal::dds::testing
