# Planner tests: the search (score, selection, determinism, anytime) and the planner thread.
# Threaded tests carry the label "threads" so that the ThreadSanitizer build runs them.
rhp_add_test(test_planner SOURCES test_search.cpp test_lookahead.cpp
             DEPS rhp::sim rhp::heuristic LABELS unit)
target_include_directories(test_planner PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
rhp_add_test(test_planner_threads SOURCES test_parallel.cpp test_planner_thread.cpp
             DEPS rhp::sim rhp::heuristic LABELS "unit;threads")
target_include_directories(test_planner_threads PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
