# rhp::config — validated YAML reading shared by every module. The YAML files themselves live in
# this folder too (world.yaml, task.yaml, ...); each module turns them into its own plain structs.
rhp_add_library(config
  SOURCES src/reader.cpp src/gripper.cpp
  PUBLIC_DEPS yaml-cpp)
target_compile_definitions(rhp_config PUBLIC RHP_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
