# rhp::heuristic — heuristics that implement sim's Heuristic interface: the scripted heuristic
# now; the learned CNN+DNN (libtorch), RRT demonstrations and training later.
file(GLOB_RECURSE RHP_HEURISTIC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(heuristic
  SOURCES ${RHP_HEURISTIC_SOURCES}
  PUBLIC_DEPS rhp::sim)
