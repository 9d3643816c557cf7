#pragma once
// Subcommand registry of the `rhp` tool. Each subcommand lives in its own translation unit and
// registers itself at static-initialisation time:
//
//   static const bool kRegistered = rhp::app::register_command(
//       {"eval", "Evaluate a heuristic/planner on random tasks", &setup_eval});
//
// `setup` adds the subcommand's options to `sub` and sets its callback; the callback returns the
// process exit code through `set_exit_code`.

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace rhp::app {

struct CommandSpec {
  std::string name;
  std::string description;
  std::function<void(CLI::App& sub)> setup;
};

bool register_command(CommandSpec spec);
const std::vector<CommandSpec>& registered_commands();

/// Exit code the running subcommand asks for (0 unless set).
void set_exit_code(int code);
int exit_code();

}  // namespace rhp::app
