rhp_add_test(test_config SOURCES test_reader.cpp DEPS rhp::config LABELS unit)
