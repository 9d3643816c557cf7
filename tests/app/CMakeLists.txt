rhp_add_test(test_evaluation SOURCES test_evaluation.cpp test_reporting.cpp DEPS rhp::app
             LABELS "unit;threads")

# `rhp arm` against `rhp virtual-arm` over the loopback bus, driven as a user would.
add_test(NAME arm_cli_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/arm_cli_test.sh $<TARGET_FILE:rhp>
                 ${PROJECT_SOURCE_DIR}/config/cell.yaml ${CMAKE_CURRENT_BINARY_DIR}/arm_cli)
set_tests_properties(arm_cli_end_to_end PROPERTIES LABELS "integration" TIMEOUT 300 RUN_SERIAL TRUE)

# `--heuristic MODEL` through the evaluation harness (builds a model file: links libtorch headers).
rhp_add_test(test_learned_agents SOURCES test_learned_agents.cpp DEPS rhp::app LABELS unit)
