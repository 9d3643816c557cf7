// `rhp`: the command-line tool (eval, demo, budget-sweep, arm, virtual-arm, rt-bench, ...).
// Subcommands register themselves (rhp/app/command.h); this file only dispatches.
#include <algorithm>
#include <exception>
#include <iostream>

#include "rhp/app/command.h"

int main(int argc, char** argv) {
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
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "rhp: error: " << e.what() << "\n";
    return 1;
  }
  return rhp::app::exit_code();
}
