# Script mode, run at build time:
#   cmake -DSOURCE_DIR=<repository> -DOUTPUT=<file.cpp> -P RhpSourceRevision.cmake
# Writes a translation unit defining rhp::heuristic::source_revision() as `git describe --always
# --dirty --tags` of SOURCE_DIR, or "unknown" without git or outside a repository. The file is
# rewritten only when the text changes, so an unchanged revision recompiles nothing.
set(revision "unknown")
find_program(RHP_GIT_EXECUTABLE git)
if(RHP_GIT_EXECUTABLE)
  execute_process(
    COMMAND ${RHP_GIT_EXECUTABLE} describe --always --dirty --tags
    WORKING_DIRECTORY ${SOURCE_DIR}
    OUTPUT_VARIABLE described
    RESULT_VARIABLE described_rc
    OUTPUT_STRIP_TRAILING_WHITESPACE
    ERROR_QUIET)
  if(described_rc EQUAL 0 AND NOT described STREQUAL "")
    set(revision "${described}")
  endif()
endif()
set(content "// Generated at build time by cmake/RhpSourceRevision.cmake: do not edit.\n\
#include \"rhp/heuristic/learned/model_info.h\"\n\
\n\
namespace rhp::heuristic {\n\
const char* source_revision() { return \"${revision}\"; }\n\
}  // namespace rhp::heuristic\n")
set(previous "")
if(EXISTS ${OUTPUT})
  file(READ ${OUTPUT} previous)
endif()
if(NOT previous STREQUAL content)
  file(WRITE ${OUTPUT} "${content}")
endif()
