// `rhp-virtual-arm`: the virtual arm as a program of its own (virtual_arm_cli.h).
#include <exception>
#include <iostream>

#include "virtual_arm_cli.h"

int main(int argc, char** argv) {
  CLI::App app{"Emulate the arm's CiA 402 drives on a CAN interface (test double)",
               "rhp-virtual-arm"};
  int exit_code = 0;
  rhp::app::add_virtual_arm_options(app, [&exit_code](int code) { exit_code = code; });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "rhp-virtual-arm: " << e.what() << "\n";
    return 1;
  }
  return exit_code;
}
