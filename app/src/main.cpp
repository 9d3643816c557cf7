// `rhp`: the command-line tool (eval, demo, budget-sweep, arm, virtual-arm, rt-bench, ...).
// Subcommands register themselves (rhp/app/command.h); this file only dispatches.
//
// Started by mpirun (`mpirun -np K rhp collect|eval|...`), every rank runs the same command in an
// MPI process group (rhp/app/process_group.h): the commands that split their work over processes
// do, the others run K times. A rank whose command throws reports the error and ends the whole job
// (MPI_Abort), so no rank waits for it forever.
#include <algorithm>
#include <exception>
#include <iostream>
#include <memory>
#include <ostream>
#include <sstream>

#include "rhp/app/command.h"
#include "rhp/app/mpi_process_group.h"
#include "rhp/app/process_group.h"

namespace {

/// Runs the command line; returns the exit code. Throws what the command throws.
int run_command(int argc, char** argv) {
  CLI::App app{"rhp — receding horizon planning for manipulation in clutter"};
  app.require_subcommand(1);
  auto commands = rhp::app::registered_commands();
  std::sort(commands.begin(), commands.end(),
            [](const auto& a, const auto& b) { return a.name < b.name; });
  for (const auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    command.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Every rank parses the same line: only the primary prints the message (or the help).
    std::ostringstream discard;
    const bool primary = rhp::app::process_group().primary();
    return app.exit(e, primary ? std::cout : discard, primary ? std::cerr : discard);
  }
  return rhp::app::exit_code();
}

}  // namespace

int main(int argc, char** argv) {
  if (rhp::app::launched_by_mpirun()) {
    try {
      rhp::app::install_process_group(rhp::app::start_mpi_process_group(argc, argv));
    } catch (const std::exception& e) {
      std::cerr << "rhp: error: cannot join the MPI job: " << e.what() << "\n";
      return 1;
    }
  }
  rhp::app::ProcessGroup& group = rhp::app::process_group();
  int code = 0;
  try {
    code = run_command(argc, argv);
  } catch (const std::exception& e) {
    if (group.size() == 1) {
      std::cerr << "rhp: error: " << e.what() << "\n";
      return 1;
    }
    std::cerr << "rhp: error (rank " << group.rank() << " of " << group.size() << "): " << e.what()
              << "\nrhp: ending every rank of the job\n";
    group.abort(1);
  }
  rhp::app::install_process_group(nullptr);  // MPI_Finalize
  return code;
}
