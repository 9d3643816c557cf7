# rhp::app — wiring shared by the executables; `rhp` (command-line tool) and `rhpd` (daemon,
# rhp/app/daemon.h; libsystemd for its readiness and watchdog notifications).
# Each `rhp` subcommand lives in its own src/cmd_<name>.cpp and registers itself (command.h).
file(GLOB RHP_APP_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_*.cpp)
file(GLOB RHP_APP_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/lib/*.cpp)
rhp_add_library(app
  SOURCES ${RHP_APP_LIB_SOURCES}
  PUBLIC_DEPS rhp::rt rhp::hal rhp::heuristic_learned rhp::heuristic rhp::sim rhp::config CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE_DEPS PkgConfig::SYSTEMD)
# rhp::app_mpi — the ranks of an OpenMPI job as rhp::app's process group (process_group.h,
# mpi_process_group.h). Only the `rhp` program links it (and so MPI).
add_library(rhp_app_mpi STATIC src/mpi/mpi_process_group.cpp)
add_library(rhp::app_mpi ALIAS rhp_app_mpi)
target_link_libraries(rhp_app_mpi PUBLIC rhp::app PRIVATE MPI::MPI_C)
# The C API only: mpi.h would otherwise pull in the (deprecated) C++ bindings and their library.
target_compile_definitions(rhp_app_mpi PRIVATE OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
add_executable(rhp src/main.cpp src/virtual_arm_cli.cpp ${RHP_APP_COMMANDS})
target_link_libraries(rhp PRIVATE rhp::app rhp::app_mpi)
# The virtual arm alone (src/virtual_arm_cli.h): the drive side only, no planner or libtorch.
add_executable(rhp-virtual-arm src/rhp_virtual_arm_main.cpp src/virtual_arm_cli.cpp)
target_link_libraries(rhp-virtual-arm PRIVATE rhp::options rhp::hal rhp::config CLI11::CLI11)
add_executable(rhpd src/rhpd_main.cpp)
target_link_libraries(rhpd PRIVATE rhp::app)
