# The scene vocabulary on its own: linking only rhp::scene shows it needs no ODE, OpenCV or torch.
rhp_add_test(test_scene SOURCES test_frames.cpp test_judgement.cpp DEPS rhp::scene LABELS unit)
