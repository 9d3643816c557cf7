# Tests of the cell's DDS layer (rhp::hal dds/). Every case that opens a participant uses its
# own domain id on loopback, with unicast discovery (no multicast).
#   test_dds_unit      IDL conversion, dds: settings fixtures and their Cyclone XML, command
#                      validation                                                   [unit]
#   test_dds_bridge    CellBridge and an operator: late joiners (scene, health), commands,
#                      the other topics, C API errors; Health's deadline and liveliness for
#                      a monitor (a SIGKILLed publisher); a recorded sample is the one on
#                      the wire (CDR)                                         [integration]
#   test_dds_security  DDS Security with material from tools/dds_security.sh: the operator
#                      steers; the observer cannot create a Command writer; participants of
#                      another CA or without security get nothing and steer nothing  [e2e]
#   test_dds_cli       `rhp dds echo` / `rhp dds send` against a CellBridge, also with the
#                      security material (an observer echoes, cannot send)   [integration]
rhp_add_test(test_dds_unit SOURCES test_dds_unit.cpp DEPS rhp::hal LABELS unit)

rhp_add_test(test_dds_bridge SOURCES test_dds_bridge.cpp test_dds_health.cpp test_dds_cdr.cpp
             DEPS rhp::hal
             LABELS integration TIMEOUT 60)
add_executable(dds_health_publisher dds_health_publisher.cpp)
target_link_libraries(dds_health_publisher PRIVATE rhp::options rhp::hal)
target_compile_definitions(test_dds_bridge
                           PRIVATE RHP_DDS_HEALTH_PUBLISHER="$<TARGET_FILE:dds_health_publisher>")
add_dependencies(test_dds_bridge dds_health_publisher)

rhp_add_test(test_dds_security SOURCES test_dds_security.cpp DEPS rhp::hal LABELS e2e TIMEOUT 60)
target_compile_definitions(test_dds_security PRIVATE RHP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

rhp_add_test(test_dds_cli SOURCES test_dds_cli.cpp DEPS rhp::hal nlohmann_json::nlohmann_json
             LABELS integration TIMEOUT 60)
target_compile_definitions(test_dds_cli PRIVATE RHP_BIN="$<TARGET_FILE:rhp>"
                           RHP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_dds_cli rhp)
