# rhp::rt — the real-time runtime: control thread, planner handoff, deadlines, timing statistics,
# RT bootstrap (SCHED_FIFO, mlockall, affinity).
file(GLOB_RECURSE RHP_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(rt
  SOURCES ${RHP_RT_SOURCES}
  PUBLIC_DEPS rhp::hal rhp::heuristic rhp::sim Threads::Threads)
