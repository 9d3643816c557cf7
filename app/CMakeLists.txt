# rhp::app — wiring shared by the executables; `rhp` (command-line tool) and `rhpd` (daemon,
# rhp/app/daemon.h; libsystemd for its readiness and watchdog notifications).
# Each `rhp` subcommand lives in its own src/cmd_<name>.cpp and registers itself (command.h).
file(GLOB RHP_APP_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_*.cpp)
file(GLOB RHP_APP_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/lib/*.cpp)
rhp_add_library(app
  SOURCES ${RHP_APP_LIB_SOURCES}
  PUBLIC_DEPS rhp::rt rhp::hal rhp::heuristic_learned rhp::heuristic rhp::sim rhp::config CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE_DEPS PkgConfig::SYSTEMD)
add_executable(rhp src/main.cpp src/virtual_arm_cli.cpp ${RHP_APP_COMMANDS})
target_link_libraries(rhp PRIVATE rhp::app)
# The virtual arm alone (src/virtual_arm_cli.h): the drive side only, no planner or libtorch.
add_executable(rhp-virtual-arm src/rhp_virtual_arm_main.cpp src/virtual_arm_cli.cpp)
target_link_libraries(rhp-virtual-arm PRIVATE rhp::options rhp::hal rhp::config CLI11::CLI11)
add_executable(rhpd src/rhpd_main.cpp)
target_link_libraries(rhpd PRIVATE rhp::app)
