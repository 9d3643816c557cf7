# Test helper: rhp_add_test(<name> SOURCES ... DEPS ... [LABELS ...] [SERIAL]) builds one gtest
# binary and registers its tests with ctest (one ctest entry per gtest case). SERIAL: its cases
# run alone (RUN_SERIAL), for timing-bounded cases that another test's load would falsify.
include(GoogleTest)
function(rhp_add_test name)
  cmake_parse_arguments(ARG "SERIAL" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE rhp::options ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE RHP_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(ARG_SERIAL)
    set(serial TRUE)
  else()
    set(serial FALSE)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_LIST ${name}_TESTS
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} RUN_SERIAL ${serial})
  # Labels are set by an include file that runs after discovery: gtest_discover_tests' PROPERTIES
  # cannot carry a list value such as "unit;threads".
  set_property(GLOBAL APPEND PROPERTY RHP_ALL_TEST_TARGETS ${name})
  if("threads" IN_LIST ARG_LABELS)
    set_property(GLOBAL APPEND PROPERTY RHP_THREADS_TEST_TARGETS ${name})
  endif()
  if(ARG_LABELS)
    set(labels_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
    file(WRITE ${labels_file}
      "if(${name}_TESTS)\n  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${ARG_LABELS}\")\nendif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_file})
  endif()
endfunction()

foreach(sub scene config sim planner heuristic hal dds perception arm rt recording interop app bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()

# threads_tests: every test binary labelled "threads" (and what it runs), so that the
# ThreadSanitizer build compiles only what `ctest -L threads` needs.
get_property(rhp_threads_test_targets GLOBAL PROPERTY RHP_THREADS_TEST_TARGETS)
add_custom_target(threads_tests)
add_dependencies(threads_tests ${rhp_threads_test_targets})
# sanitizer_tests: what `ctest -LE "vcan|lint"` runs (every gtest binary and the programs the
# end-to-end scripts start), without the benchmarks: the ASan/UBSan build compiles only this.
get_property(rhp_all_test_targets GLOBAL PROPERTY RHP_ALL_TEST_TARGETS)
add_custom_target(sanitizer_tests)
add_dependencies(sanitizer_tests ${rhp_all_test_targets} rhp rhpd rhp-virtual-arm)

# Every C++ source follows the root .clang-format.
add_test(NAME format_check COMMAND ${PROJECT_SOURCE_DIR}/tools/check_format.sh)
set_tests_properties(format_check PROPERTIES LABELS "lint")
