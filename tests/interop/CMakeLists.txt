# Interoperability with other tools (rhp::recording, rhp::hal can/):
#   test_interop   a recorded session exported as MCAP and read back by an independent reader
#                  written from the MCAP specification; the CAN log reader against logs in the
#                  formats candump writes (-l, -L, -x, -N, -t z, -d), good and bad   [unit]
rhp_add_test(test_interop SOURCES test_mcap_export.cpp test_can_log_formats.cpp
             DEPS rhp::recording rhp::hal nlohmann_json::nlohmann_json LABELS unit)
target_include_directories(test_interop PRIVATE ${PROJECT_SOURCE_DIR}/tests/recording)
