# Tests of the cell's DDS layer (rhp::hal dds/).
#   test_dds_unit      IDL conversion, dds: settings fixtures and their Cyclone XML, command
#                      validation                                                   [unit]
#   test_dds_bridge    CellBridge and an operator on loopback: late joiner, commands, the
#                      other topics; one domain id per case                  [integration]
rhp_add_test(test_dds_unit SOURCES test_dds_unit.cpp DEPS rhp::hal LABELS unit)
rhp_add_test(test_dds_bridge SOURCES test_dds_bridge.cpp DEPS rhp::hal LABELS integration
             TIMEOUT 60)
#   test_dds_security  DDS Security with material from tools/dds_security.sh: the operator
#                      steers; the observer cannot create a Command writer; participants of
#                      another CA or without security get nothing and steer nothing      [e2e]
rhp_add_test(test_dds_security SOURCES test_dds_security.cpp DEPS rhp::hal LABELS e2e TIMEOUT 60)
target_compile_definitions(test_dds_security PRIVATE RHP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
