# The session recorder, reader and checker (rhp::recording).
# Single-threaded behaviour on virtual time: the format, the reader's verdicts on damaged files,
# manifest validation, drops, a failing disk (in a child process).
rhp_add_test(test_recording SOURCES test_recording.cpp DEPS rhp::recording nlohmann_json::nlohmann_json
             LABELS unit)
# Several producer threads against the writer thread (also run under TSan), and the crash case:
# a child process recording at a high rate is killed with SIGKILL and its session checked.
rhp_add_test(test_recording_threads SOURCES test_recording_threads.cpp test_recording_crash.cpp
             DEPS rhp::recording nlohmann_json::nlohmann_json LABELS threads)
# Replaces the global operator new to count allocations on a producer thread: its own binary.
rhp_add_test(test_recording_alloc SOURCES test_recording_alloc.cpp DEPS rhp::recording
             LABELS threads)
target_include_directories(test_recording_alloc PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
