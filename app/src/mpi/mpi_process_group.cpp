#include "rhp/app/mpi_process_group.h"

#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace rhp::app {
namespace {

void check(int status, const char* call) {
  if (status == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(status, text, &length);
  throw std::runtime_error(std::string(call) + " failed: " + std::string(text, length));
}

/// Waits for a non-blocking collective without spinning: a rank that waits for the others (rank
/// 0 for the last episodes, the ranks for rank 0's optimisation) leaves the cores to them.
void wait_for(MPI_Request& request, const char* call) {
  for (;;) {
    int done = 0;
    check(MPI_Test(&request, &done, MPI_STATUS_IGNORE), call);
    if (done != 0) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

int count_of(std::size_t bytes, const char* what) {
  if (bytes > static_cast<std::size_t>(INT_MAX))
    throw std::runtime_error(std::string(what) + ": " + std::to_string(bytes) +
                             " bytes exceed one MPI message (2 GiB)");
  return static_cast<int>(bytes);
}

class MpiProcessGroup final : public ProcessGroup {
 public:
  MpiProcessGroup() {
    check(MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN), "MPI_Comm_set_errhandler");
    check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
    check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
    // The ranks on this machine (OpenMPI names their count); they share its cores.
    const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
    local_size_ = local != nullptr ? std::max(1, std::atoi(local)) : 1;
  }
  ~MpiProcessGroup() override {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (finalized == 0) MPI_Finalize();
  }
  MpiProcessGroup(const MpiProcessGroup&) = delete;
  MpiProcessGroup& operator=(const MpiProcessGroup&) = delete;

  [[nodiscard]] int rank() const override { return rank_; }
  [[nodiscard]] int size() const override { return size_; }
  [[nodiscard]] int local_size() const override { return local_size_; }

  std::vector<std::string> gather(const std::string& bytes) override {
    const int mine = count_of(bytes.size(), "gather");
    std::vector<int> counts(primary() ? size_ : 0);
    MPI_Request request = MPI_REQUEST_NULL;
    check(MPI_Igather(&mine, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD, &request),
          "MPI_Igather");
    wait_for(request, "MPI_Igather");
    std::vector<int> offsets(counts.size());
    std::string all;
    if (primary()) {
      std::int64_t total = 0;
      for (std::size_t r = 0; r < counts.size(); ++r) {
        offsets[r] = count_of(static_cast<std::size_t>(total), "gather");
        total += counts[r];
      }
      all.resize(static_cast<std::size_t>(count_of(static_cast<std::size_t>(total), "gather")));
    }
    check(MPI_Igatherv(bytes.data(), mine, MPI_BYTE, all.data(), counts.data(), offsets.data(),
                       MPI_BYTE, 0, MPI_COMM_WORLD, &request),
          "MPI_Igatherv");
    wait_for(request, "MPI_Igatherv");
    std::vector<std::string> out;
    for (std::size_t r = 0; r < counts.size(); ++r)
      out.push_back(
          all.substr(static_cast<std::size_t>(offsets[r]), static_cast<std::size_t>(counts[r])));
    return out;
  }

  std::string broadcast(const std::string& bytes) override {
    int count = primary() ? count_of(bytes.size(), "broadcast") : 0;
    MPI_Request request = MPI_REQUEST_NULL;
    check(MPI_Ibcast(&count, 1, MPI_INT, 0, MPI_COMM_WORLD, &request), "MPI_Ibcast");
    wait_for(request, "MPI_Ibcast");
    std::string out = primary() ? bytes : std::string(static_cast<std::size_t>(count), '\0');
    check(MPI_Ibcast(out.data(), count, MPI_BYTE, 0, MPI_COMM_WORLD, &request), "MPI_Ibcast");
    wait_for(request, "MPI_Ibcast");
    return out;
  }

  void barrier() override {
    MPI_Request request = MPI_REQUEST_NULL;
    check(MPI_Ibarrier(MPI_COMM_WORLD, &request), "MPI_Ibarrier");
    wait_for(request, "MPI_Ibarrier");
  }

  [[noreturn]] void abort(int code) override {
    std::cerr.flush();
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);  // MPI_Abort does not return; should it, end this process at least
  }

 private:
  int rank_ = 0;
  int size_ = 1;
  int local_size_ = 1;
};

}  // namespace

bool launched_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr;
}

std::unique_ptr<ProcessGroup> start_mpi_process_group(int& argc, char**& argv) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized == 0 && MPI_Init(&argc, &argv) != MPI_SUCCESS)
    throw std::runtime_error("MPI_Init failed");
  return std::make_unique<MpiProcessGroup>();
}

}  // namespace rhp::app
