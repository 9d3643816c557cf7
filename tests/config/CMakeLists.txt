rhp_add_test(test_config SOURCES test_reader.cpp test_gripper.cpp DEPS rhp::config LABELS unit)
