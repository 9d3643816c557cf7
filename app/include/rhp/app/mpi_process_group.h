#pragma once
// The ranks of an OpenMPI job as a ProcessGroup (process_group.h). In the library rhp::app_mpi,
// which only the `rhp` program links; everything else (rhpd, the real-time programs) stays free of
// MPI.

#include <memory>

#include "rhp/app/process_group.h"

namespace rhp::app {

/// True if OpenMPI's mpirun (or mpiexec) started this process: its environment names the job's
/// size (OMPI_COMM_WORLD_SIZE). Makes no MPI call.
bool launched_by_mpirun();

/// Initialises MPI (once per process) and returns MPI_COMM_WORLD as a group; destroying the group
/// finalises MPI. MPI errors are reported as std::runtime_error naming the call (the communicator
/// returns errors instead of aborting). Throws std::runtime_error if MPI cannot start.
std::unique_ptr<ProcessGroup> start_mpi_process_group(int& argc, char**& argv);

}  // namespace rhp::app
