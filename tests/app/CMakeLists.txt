rhp_add_test(test_evaluation SOURCES test_evaluation.cpp DEPS rhp::app LABELS "unit;threads")
