# Shared compile options for every rhp target. One place, so that warnings, -Werror and the
# sanitizers are the same everywhere.

if(DEFINED ENV{CI} AND NOT "$ENV{CI}" STREQUAL "" AND NOT "$ENV{CI}" STREQUAL "false")
  set(_rhp_werror_default ON)
else()
  set(_rhp_werror_default OFF)
endif()
option(RHP_WERROR "Treat warnings as errors (on by default under CI)" ${_rhp_werror_default})

set(RHP_SANITIZE "" CACHE STRING "Sanitizers to build with: '', 'address,undefined' or 'thread'")
set_property(CACHE RHP_SANITIZE PROPERTY STRINGS "" "address,undefined" "thread")

add_library(rhp_options INTERFACE)
add_library(rhp::options ALIAS rhp_options)
target_compile_options(rhp_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(RHP_WERROR)
  target_compile_options(rhp_options INTERFACE -Werror)
endif()

if(RHP_SANITIZE)
  if(RHP_SANITIZE STREQUAL "thread")
    set(_rhp_san_flags -fsanitize=thread)
  elseif(RHP_SANITIZE STREQUAL "address,undefined")
    set(_rhp_san_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined)
  else()
    message(FATAL_ERROR "RHP_SANITIZE='${RHP_SANITIZE}' is not one of '', 'address,undefined', 'thread'")
  endif()
  # -g1 (after the build type's -g, so it wins): line tables for the sanitizers' stack traces.
  # Full debug info costs build time and 2.6x the object size, and both sanitizer builds are part
  # of every test run.
  target_compile_options(rhp_options INTERFACE ${_rhp_san_flags} -fno-omit-frame-pointer -g1)
  target_link_options(rhp_options INTERFACE ${_rhp_san_flags})
  target_compile_definitions(rhp_options INTERFACE RHP_SANITIZED=1)
endif()

# rhp_add_library(<name> SOURCES ... DEPS ...): a library target rhp_<name> (alias rhp::<name>)
# with its public headers under <folder>/include.
function(rhp_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    # A module whose sources are not written yet still gets its target, so dependents link.
    set(ARG_SOURCES ${CMAKE_CURRENT_BINARY_DIR}/rhp_${name}_empty.cpp)
    file(WRITE ${ARG_SOURCES} "namespace rhp { int ${name}_module_linked = 0; }\n")
  endif()
  add_library(rhp_${name} STATIC ${ARG_SOURCES})
  add_library(rhp::${name} ALIAS rhp_${name})
  target_include_directories(rhp_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(rhp_${name} PUBLIC rhp::options ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(rhp_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
