# Camera and perception (rhp::hal camera/, perception/).
#   test_perception_unit   camera config fixtures, pinhole model, renderer determinism, marker
#                          perception on rendered frames (poses, height correction, problems),
#                          calibration from rendered frames, frame sources        [unit]
#   test_perception_socket frames between processes over a Unix socket (FrameServer,
#                          SocketFrameSource): integrity, drops, timeouts  [unit threads]
rhp_add_test(test_perception_unit SOURCES test_perception.cpp test_camera.cpp test_frame_source.cpp DEPS rhp::hal LABELS unit)
rhp_add_test(test_perception_socket SOURCES test_frame_socket.cpp DEPS rhp::hal
             LABELS "unit;threads")

# `rhp calibrate` end to end: from the virtual camera, and its refusals.
add_test(NAME calibrate_cli_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_cli_test.sh $<TARGET_FILE:rhp>
                 ${CMAKE_CURRENT_BINARY_DIR}/calibrate_cli)
set_tests_properties(calibrate_cli_end_to_end PROPERTIES LABELS "integration" TIMEOUT 120)
