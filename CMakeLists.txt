cmake_minimum_required(VERSION 3.22)
project(rhp VERSION 0.1.0 DESCRIPTION "Receding horizon planning for manipulation in clutter" LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

include(cmake/RhpOptions.cmake)
include(cmake/RhpDependencies.cmake)

enable_testing()

# Libraries, in dependency order: config <- sim <- heuristic <- app; config <- hal <- rt <- app.
# rt/lockfree (rhp::lockfree: lock-free primitives and the clock) and sim/scene (rhp::scene: the
# scene, action, jaw, frames and judgement vocabulary) are std-only and come first: sim, hal and
# rt all use them.
add_subdirectory(rt/lockfree)
add_subdirectory(sim/scene)
add_subdirectory(config)
add_subdirectory(sim)
add_subdirectory(heuristic)
add_subdirectory(hal)
add_subdirectory(rt)
add_subdirectory(app)
add_subdirectory(tests)
