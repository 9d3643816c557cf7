# rhp::lockfree — the light, header-only base of the real-time runtime: the lock-free primitives
# (SPSC queue, latest-value mailbox, triple buffer) and the one injectable monotonic time base.
# Standard library and POSIX clocks only, no rhp dependency: hal (CAN master, CAN log), sim (the
# planner thread's handoff and deadlines) and rt (the control loop, loggers) all link it, and hal
# may not depend on rt (rt depends on hal), so it is a target of its own, a sibling of rt's main
# library in rt's folder.
add_library(rhp_lockfree INTERFACE)
add_library(rhp::lockfree ALIAS rhp_lockfree)
target_include_directories(rhp_lockfree INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rhp_lockfree INTERFACE rhp::options Threads::Threads)
