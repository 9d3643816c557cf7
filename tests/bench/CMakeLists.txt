# Google Benchmark targets: each bench_<name>.cpp becomes build/bin/bench_<name>.
# Benchmarks are commands, not tests: they compare ratios measured side by side in one run.
file(GLOB RHP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
# bench_dds is a plain command (two processes and ddsperf, not Google Benchmark) and needs only
# hal: built on its own so that it does not wait for rhp::app and libtorch.
list(REMOVE_ITEM RHP_BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_dds.cpp)
add_executable(bench_dds bench_dds.cpp)
target_link_libraries(bench_dds PRIVATE rhp::options rhp::hal nlohmann_json::nlohmann_json)
# The perception benchmark is a plain command over rhp::hal (no simulator, no libtorch).
list(REMOVE_ITEM RHP_BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_perception.cpp)
add_executable(bench_perception bench_perception.cpp)
target_link_libraries(bench_perception PRIVATE rhp::options rhp::hal)
foreach(source ${RHP_BENCH_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE rhp::options rhp::app benchmark::benchmark PkgConfig::ODE)
endforeach()
# The network benchmark needs libtorch; no other benchmark links it.
if(TARGET bench_network)
  target_link_libraries(bench_network PRIVATE rhp::heuristic_learned)
  target_include_directories(bench_network PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
endif()
