# rhp::hal — hardware abstraction: CAN transports, CANopen master and CiA 402 drives, the drive
# side for the virtual arm, arm kinematics, DDS, camera and perception.
file(GLOB_RECURSE RHP_HAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(hal
  SOURCES ${RHP_HAL_SOURCES}
  PUBLIC_DEPS rhp::lockfree rhp::scene rhp::config Eigen3::Eigen Threads::Threads
              opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio opencv_calib3d
              opencv_aruco)
