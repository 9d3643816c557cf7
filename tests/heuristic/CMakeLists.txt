rhp_add_test(test_scripted_heuristic SOURCES test_scripted.cpp DEPS rhp::heuristic LABELS unit)
