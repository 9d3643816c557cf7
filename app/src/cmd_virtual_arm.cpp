// `rhp virtual-arm`: the arm's drives on a CAN interface (virtual_arm_cli.h).
#include "rhp/app/command.h"
#include "virtual_arm_cli.h"

namespace {

void setup(CLI::App& sub) {
  rhp::app::add_virtual_arm_options(sub, [](int code) { rhp::app::set_exit_code(code); });
}

const bool kRegistered = rhp::app::register_command(
    {"virtual-arm", "Emulate the arm's CiA 402 drives on a CAN interface (test double)", &setup});

}  // namespace
