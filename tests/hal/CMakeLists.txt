# Tests of the CAN side (rhp::hal can/, canopen/, virtual_arm/).
#   test_hal_can_unit         codec, 402, SDO, log format and stamps, bus load, config
#                             fixtures                                           [unit]
#   test_hal_can_loopback     loopback bus, master + virtual arm (separate `rhp virtual-arm`
#                             process) over the in-host loopback bus; drives supervising a
#                             master process that gets SIGKILLed; the master's supervision on
#                             an injected virtual clock; the CAN log's order under two
#                             producer threads; the virtual arm's injections as the master
#                             sees them                                   [integration threads]
#   test_hal_vcan             the same integration cases on a real vcan0, run inside the VM of
#                             tools/vcan_vm.sh, as ONE ctest entry (one boot)  [vcan]
#   test_hal_v4l2             the V4L2 camera source on the capture node of the kernel's vivid
#                             driver (a virtual webcam) in that VM, as ONE ctest entry  [vcan]
rhp_add_test(test_hal_can_unit SOURCES test_can_unit.cpp test_bus_load.cpp DEPS rhp::hal
             LABELS unit)

rhp_add_test(test_hal_can_loopback SOURCES test_loopback_bus.cpp test_master_integration.cpp
             test_drive_supervision.cpp test_master_clock.cpp test_can_log_threads.cpp
             test_virtual_arm_faults.cpp
             DEPS rhp::hal LABELS "integration;threads" TIMEOUT 300 SERIAL)
target_compile_definitions(test_hal_can_loopback PRIVATE RHP_BIN="$<TARGET_FILE:rhp>")
add_dependencies(test_hal_can_loopback rhp)

# Not discovered by gtest (it needs vcan0): registered once, run inside the VM.
add_executable(test_hal_vcan test_master_integration.cpp test_drive_supervision.cpp
               test_vcan_extra.cpp)
target_link_libraries(test_hal_vcan PRIVATE rhp::options rhp::hal GTest::gtest GTest::gtest_main)
# Inside the emulated VM the drives are the standalone rhp-virtual-arm: every start of `rhp`
# (libtorch's static initialisation) costs seconds there, and these cases start the arm a dozen
# times. The host's loopback cases run `rhp virtual-arm`: the same code (app/src/virtual_arm_cli.h).
target_compile_definitions(test_hal_vcan PRIVATE RHP_VCAN_TEST=1
                           RHP_VIRTUAL_ARM_BIN="$<TARGET_FILE:rhp-virtual-arm>"
                           RHP_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
set_target_properties(test_hal_vcan PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(test_hal_vcan rhp-virtual-arm)
add_test(NAME hal_vcan_vm
         COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan_vm.sh --cache ${CMAKE_BINARY_DIR}/vcan-vm
                 --timeout 840 -- $<TARGET_FILE:test_hal_vcan>)
# RUN_SERIAL: the emulated VM takes a whole core for a minute; timing-sensitive tests must not
# share the machine with it.
set_tests_properties(hal_vcan_vm PROPERTIES LABELS vcan TIMEOUT 900 RUN_SERIAL TRUE)

# Not discovered by gtest either (it needs vivid's /dev/video*): one boot of the same VM.
add_executable(test_hal_v4l2 test_v4l2_device.cpp)
target_link_libraries(test_hal_v4l2 PRIVATE rhp::options rhp::hal GTest::gtest GTest::gtest_main)
set_target_properties(test_hal_v4l2 PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME hal_v4l2_vm
         COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan_vm.sh --cache ${CMAKE_BINARY_DIR}/vcan-vm
                 --timeout 540 -- $<TARGET_FILE:test_hal_v4l2>)
# RUN_SERIAL as hal_vcan_vm (which also shares its VM cache with it).
set_tests_properties(hal_v4l2_vm PROPERTIES LABELS vcan TIMEOUT 600 RUN_SERIAL TRUE)
