# Single-threaded, deterministic (virtual clock) tests of the real-time runtime and of the
# lock-free primitives (rhp::lockfree).
rhp_add_test(test_rt SOURCES test_histogram.cpp test_control_loop.cpp test_arm_motion.cpp
             test_rt_setup.cpp test_lockfree.cpp test_executive_config.cpp
             DEPS rhp::rt LABELS unit)
# Two-thread tests (SPSC queue, mailbox, triple buffer, RT log writer, the loop on its own
# thread, the arm controller's snapshot mailbox over a CANopen master); also run under TSan.
rhp_add_test(test_rt_threads SOURCES test_lockfree_threads.cpp test_rt_log.cpp
             test_loop_thread.cpp test_arm_controller.cpp
             DEPS rhp::rt LABELS threads)
# Replaces the global operator new to count allocations on the control thread: its own binary.
# Includes the arm controller over the CANopen master and the virtual arm on the loopback bus.
rhp_add_test(test_rt_alloc SOURCES test_no_alloc.cpp DEPS rhp::rt LABELS threads TIMEOUT 600)
# The executive with a fake decision source: lockstep tests on virtual time, and the executive
# and the control loop on their own threads (label threads: also run under TSan).
rhp_add_test(test_executive SOURCES test_executive.cpp DEPS rhp::rt LABELS threads)
target_include_directories(test_rt_alloc PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
