# Tests of the cell's DDS layer (rhp::hal dds/).
#   test_dds_unit      IDL conversion, dds: settings fixtures and their Cyclone XML, command
#                      validation                                                   [unit]
#   test_dds_bridge    CellBridge and an operator on loopback: late joiner, commands, the
#                      other topics; one domain id per case                  [integration]
rhp_add_test(test_dds_unit SOURCES test_dds_unit.cpp DEPS rhp::hal LABELS unit)
rhp_add_test(test_dds_bridge SOURCES test_dds_bridge.cpp DEPS rhp::hal LABELS integration
             TIMEOUT 60)
