rhp_add_test(test_arm SOURCES test_kinematics.cpp test_arm_config.cpp test_trajectory.cpp
             DEPS rhp::hal LABELS unit)
target_include_directories(test_arm PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
