# rhp::recording — crash-safe session recording (the session format, version 1, described in
# docs/session-format.md): the SessionRecorder that producers on any thread, the control thread
# included, hand records to without blocking, the stream reader and the session checker. It links
# hal for the can-utils log reader and nlohmann_json for the manifest, never sim or heuristic:
# ODE and libtorch stay out of every binary that records.
file(GLOB_RECURSE RHP_RECORDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rhp_add_library(recording
  SOURCES ${RHP_RECORDING_SOURCES}
  PUBLIC_DEPS rhp::lockfree rhp::hal Threads::Threads
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
