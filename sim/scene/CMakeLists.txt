# rhp::scene — the vocabulary every module speaks: the observed scene (objects with identity,
# shape and pose, the tool, the target region), the frames (table, cell, tool) and the one
# conversion between them, the action (in the tool frame as planned, in the cell frame as the arm
# executes it), the jaw command, and the success/drop judgement of a scene. Standard library only
# (no ODE, OpenCV, Eigen or torch), so hal and rt link it without pulling in the simulation.
#
# Why in sim/: the scene is what the simulation is about and the folder a reader looks in for
# "the scene"; it is a target of its own beside sim's main library (as rt/lockfree is beside rt's)
# because sim, heuristic, hal and rt all use it and only sim may link ODE.
rhp_add_library(scene
  SOURCES src/frames.cpp src/action.cpp src/scene.cpp src/judgement.cpp)
