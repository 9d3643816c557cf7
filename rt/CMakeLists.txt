# rhp::rt — the real-time runtime: control thread, arm controller, deadlines, timing statistics,
# RT log, RT bootstrap (SCHED_FIFO, mlockall, affinity), and the executive (non-real-time: asks
# the planner ahead, checks its answers against the arm, hands trajectories to the control
# thread). It links hal (the CANopen master it drives, the arm's kinematics), rhp::scene (through
# hal) and rhp::lockfree, never sim or heuristic: the planner reaches the runtime only through
# rt's DecisionSource interface, implemented in app's wiring, so neither ODE nor libtorch is
# linked into a binary that only needs the runtime. rt/recording (rhp::recording, the session
# recorder and reader) is a target of its own that rt re-exports.
add_subdirectory(recording)
file(GLOB_RECURSE RHP_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
find_package(ZLIB REQUIRED)
rhp_add_library(rt
  SOURCES ${RHP_RT_SOURCES}
  PUBLIC_DEPS rhp::lockfree rhp::hal rhp::recording Threads::Threads
  PRIVATE_DEPS ZLIB::ZLIB)
