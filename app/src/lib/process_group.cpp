#include "rhp/app/process_group.h"

#include <algorithm>
#include <cstdlib>
#include <thread>

namespace rhp::app {
namespace {

/// One process alone: every collective call returns its own argument.
class SingleProcess final : public ProcessGroup {
 public:
  [[nodiscard]] int rank() const override { return 0; }
  [[nodiscard]] int size() const override { return 1; }
  [[nodiscard]] int local_size() const override { return 1; }
  std::vector<std::string> gather(const std::string& bytes) override { return {bytes}; }
  std::string broadcast(const std::string& bytes) override { return bytes; }
  void barrier() override {}
  [[noreturn]] void abort(int code) override { std::exit(code); }
};

std::unique_ptr<ProcessGroup>& installed() {
  static std::unique_ptr<ProcessGroup> group = std::make_unique<SingleProcess>();
  return group;
}

}  // namespace

ProcessGroup& process_group() {
  return *installed();
}

void install_process_group(std::unique_ptr<ProcessGroup> group) {
  installed() = group ? std::move(group) : std::make_unique<SingleProcess>();
}

int threads_per_process(int requested) {
  if (requested > 0) return requested;
  const int cores = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, process_group().local_size()));
}

}  // namespace rhp::app
