# rhp::heuristic — heuristics that implement sim's Heuristic interface without libtorch: the
# scripted heuristic (sources: src/*.cpp, not recursive, so that src/learned/ stays out).
file(GLOB RHP_HEURISTIC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(heuristic
  SOURCES ${RHP_HEURISTIC_SOURCES}
  PUBLIC_DEPS rhp::sim)
# The shipped models (heuristic/models/<space>.model, see tools/train_models.sh).
target_compile_definitions(rhp_heuristic PRIVATE RHP_MODEL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")

# rhp::heuristic_learned — the learned CNN+DNN heuristic (libtorch): abstract image, network,
# batched inference, LearnedHeuristic, model files, loss math (sources: src/learned/*.cpp, headers:
# include/rhp/heuristic/learned/). Only this target and the programs that need it link libtorch:
# rhp::heuristic, rhp::rt and the real-time binaries do not. Headers that include torch say so in
# their first line; image.h, model_info.h and learned_heuristic.h are torch-free.
file(GLOB RHP_HEURISTIC_LEARNED_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/src/learned/*.cpp)
set(RHP_SOURCE_REVISION_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/source_revision.cpp)
# Runs on every build; rewrites the generated file only when `git describe` changes.
add_custom_target(rhp_source_revision
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${RHP_SOURCE_REVISION_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/RhpSourceRevision.cmake
  BYPRODUCTS ${RHP_SOURCE_REVISION_CPP}
  COMMENT "Source revision for model files"
  VERBATIM)
rhp_add_library(heuristic_learned
  SOURCES ${RHP_HEURISTIC_LEARNED_SOURCES} ${RHP_SOURCE_REVISION_CPP}
  PUBLIC_DEPS rhp::heuristic torch)
add_dependencies(rhp_heuristic_learned rhp_source_revision)
rhp_torch_precompiled_headers(rhp_heuristic_learned)
set_source_files_properties(src/learned/image.cpp src/learned/model_info.cpp
                            ${RHP_SOURCE_REVISION_CPP} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
