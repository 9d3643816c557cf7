# Third-party dependencies, all from Debian 12 packages (tools/install_deps.sh installs them).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(fcl REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode)
pkg_check_modules(CCD REQUIRED IMPORTED_TARGET ccd)
# sd_notify(3): rhpd's readiness and watchdog keep-alive under systemd (app/).
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# libtorch (Debian's libtorch-dev ships TorchConfig.cmake in the default search path). Found here so
# that its imported targets are visible everywhere; only rhp::heuristic_learned and the programs
# that use it link them (see heuristic/CMakeLists.txt).
find_package(Torch REQUIRED)
# rhp_torch_precompiled_headers(<target>): precompiles the libtorch headers rhp uses for the
# target's sources. A translation unit using them costs 13-30 s of CPU (Release); parsing is then
# paid once per target, code generation still per unit: measured on heuristic_learned and its test
# (9 units), 185 s of CPU instead of 230 s. Sources that need no torch opt out with the
# SKIP_PRECOMPILE_HEADERS source property.
function(rhp_torch_precompiled_headers target)
  target_precompile_headers(${target} PRIVATE
    <torch/types.h> <torch/nn/module.h> <torch/nn/modules/conv.h> <torch/nn/modules/linear.h>
    <torch/serialize/archive.h>)
endfunction()
# Cyclone DDS (C API, idlc and its idlc_generate() function): the cell's topics (hal/dds).
find_package(CycloneDDS REQUIRED)
# OpenMPI (C API): `mpirun -np K rhp collect|eval|...` splits the work over ranks. Only the `rhp`
# program links it, through rhp::app_mpi (app/); rhpd and the real-time programs do not.
find_package(MPI REQUIRED COMPONENTS C)
