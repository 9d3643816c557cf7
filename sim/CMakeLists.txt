# rhp::sim — the ODE world of the table task, task generator, action spaces, rewards, episode
# rules, snapshot/restore, abstract-image renderer, heuristic interface, roll-outs and RHP search.
# Its vocabulary (scene, action, jaw, frames, judgement) is the light target rhp::scene in scene/.
file(GLOB_RECURSE RHP_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(sim
  SOURCES ${RHP_SIM_SOURCES}
  PUBLIC_DEPS rhp::lockfree rhp::scene rhp::config Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
              opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
  PRIVATE_DEPS PkgConfig::ODE PkgConfig::CCD fcl)
