#include "rhp/app/command.h"

#include <atomic>

namespace rhp::app {
namespace {
std::vector<CommandSpec>& registry() {
  static std::vector<CommandSpec> commands;
  return commands;
}
std::atomic<int> g_exit_code{0};
}  // namespace

bool register_command(CommandSpec spec) {
  registry().push_back(std::move(spec));
  return true;
}

const std::vector<CommandSpec>& registered_commands() {
  return registry();
}
void set_exit_code(int code) {
  g_exit_code.store(code);
}
int exit_code() {
  return g_exit_code.load();
}

}  // namespace rhp::app
