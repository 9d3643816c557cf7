# rhp::hal — hardware abstraction: CAN transports, CANopen master and CiA 402 drives, the drive
# side for the virtual arm, arm kinematics, DDS, camera and perception.
file(GLOB_RECURSE RHP_HAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# The cell's DDS types: idlc generates rhp_cell.c/.h into the build tree at build time. The
# generated C is compiled once, into its own library without the project's C++ warning flags.
idlc_generate(TARGET rhp_cell_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/dds/rhp_cell.idl
              DEFAULT_EXTENSIBILITY final)
add_library(rhp_cell_types STATIC ${CMAKE_CURRENT_BINARY_DIR}/rhp_cell.c)
# The IDL text itself, for recordings and exports that describe their samples (wire_schema.h).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dds/rhp_cell.idl)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/dds/rhp_cell.idl RHP_CELL_IDL)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/dds/cell_idl_text.h.in
               ${CMAKE_CURRENT_BINARY_DIR}/rhp_cell_idl_text.h @ONLY)
target_include_directories(rhp_cell_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(rhp_cell_types PUBLIC CycloneDDS::ddsc)
set_target_properties(rhp_cell_types PROPERTIES POSITION_INDEPENDENT_CODE ON)
rhp_add_library(hal
  SOURCES ${RHP_HAL_SOURCES}
  PUBLIC_DEPS rhp::lockfree rhp::scene rhp::config Eigen3::Eigen Threads::Threads
              opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio opencv_calib3d
              opencv_aruco
              rhp_cell_types)
