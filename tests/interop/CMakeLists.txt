# Interoperability with other tools (rhp::recording, rhp::hal can/):
#   test_interop   a recorded session exported as MCAP and read back by an independent reader
#                  written from the MCAP specification; the CAN log reader against logs in the
#                  formats candump writes (-l, -L, -x, -N, -t z, -d), good and bad   [unit]
rhp_add_test(test_interop SOURCES test_mcap_export.cpp test_can_log_formats.cpp
             DEPS rhp::recording rhp::hal nlohmann_json::nlohmann_json LABELS unit)
target_include_directories(test_interop PRIVATE ${PROJECT_SOURCE_DIR}/tests/recording)
#   test_interop_cli   `rhp can-log check` and `rhp session export --mcap` / `export-video` as
#                      a user runs them (the rhp binary)                          [integration]
rhp_add_test(test_interop_cli SOURCES test_interop_cli.cpp
             DEPS rhp::recording nlohmann_json::nlohmann_json LABELS integration)
target_include_directories(test_interop_cli PRIVATE ${PROJECT_SOURCE_DIR}/tests/recording)
target_compile_definitions(test_interop_cli PRIVATE RHP_BIN="$<TARGET_FILE:rhp>")
add_dependencies(test_interop_cli rhp)
