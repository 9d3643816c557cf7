# Camera and perception (rhp::hal camera/, perception/).
#   test_perception_unit   camera config fixtures, pinhole model, renderer determinism, marker
#                          perception on rendered frames (poses, height correction, problems),
#                          calibration from rendered frames, frame sources        [unit]
#   test_perception_socket frames between processes over a Unix socket (FrameServer,
#                          SocketFrameSource): integrity, drops, timeouts  [unit threads]
rhp_add_test(test_perception_unit SOURCES test_perception.cpp test_camera.cpp test_frame_source.cpp DEPS rhp::hal LABELS unit)
rhp_add_test(test_perception_socket SOURCES test_frame_socket.cpp DEPS rhp::hal
             LABELS "unit;threads")
