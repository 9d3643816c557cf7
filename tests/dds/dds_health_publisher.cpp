// The daemon stand-in of test_dds_health: a CellBridge on loopback in the DDS domain given as
// the only argument, publishing the health of component "daemon" twice a second until it is
// killed.
//   dds_health_publisher <domain id>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: dds_health_publisher <domain id>\n";
    return 2;
  }
  using namespace rhp::hal::dds;
  CellBridge bridge(testing::loopback_settings(std::atoi(argv[1])));
  for (std::int64_t stamp_ns = 1;; ++stamp_ns) {  // the bridge numbers the samples
    const DdsResult r = bridge.publish_health({"", "daemon", stamp_ns, 0, HealthLevel::kOk, ""});
    if (!r.ok()) std::cerr << "dds_health_publisher: " << r.message << "\n";
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}
