# remnant_core: the portable C11 controller core (fixed point, no heap, no float, no I/O).
# remnant_core_nofp: the same sources built with -mgeneral-regs-only (x86-64 gcc), so any
# floating-point use is a build error; part of `all`. It links remnant_wire_nofp, the wire codec
# built the same way (protocol/CMakeLists.txt).
# Both link the wire contract (remnant_wire.h, generated from protocol/schema.toml) PUBLIC:
# the parameter table, the defaults and the _Static_assert ties (wire_check.c) are made from it.
set(RM_CORE_SOURCES
  src/table.c
  src/table_uniform.c
  src/model.c
  src/law.c
  src/law_baseline.c
  src/law_newton.c
  src/law_secant.c
  src/law_safe_secant.c
  src/hold.c
  src/learn.c
  src/core.c
  src/command.c
  src/param.c
  src/channel.c
  src/scheduler.c
  src/mirror.c
  src/status.c
  src/index.c
  src/strerror.c
  src/wire_check.c)
set(RM_CORE_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)

# Channels per node: RM_MAX_CHANNELS of the core, PUBLIC so the glue, the ports and the tests
# that link remnant_core are built with the same value (the structs' sizes depend on it).
set(REMNANT_MAX_CHANNELS 256 CACHE STRING "channels per node (RM_MAX_CHANNELS), 1..1024")
if(NOT REMNANT_MAX_CHANNELS MATCHES "^[0-9]+$" OR REMNANT_MAX_CHANNELS LESS 1 OR REMNANT_MAX_CHANNELS GREATER 1024)
  message(FATAL_ERROR "REMNANT_MAX_CHANNELS must be 1..1024, not '${REMNANT_MAX_CHANNELS}'")
endif()

# rm_core_library(<target> <channels>): the core built for <channels> channels per node.
function(rm_core_library name channels)
  add_library(${name} STATIC ${RM_CORE_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/include)
  target_link_libraries(${name} PUBLIC remnant_wire)
  target_compile_definitions(${name} PUBLIC RM_MAX_CHANNELS=${channels})
  target_compile_options(${name} PRIVATE ${RM_CORE_WARNINGS})
  set_target_properties(${name} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endfunction()

rm_core_library(remnant_core ${REMNANT_MAX_CHANNELS})
# the unit tests of core and glue also run at the largest node (tests/unit/*/CMakeLists.txt)
rm_core_library(remnant_core_1024 1024)

add_library(remnant_core_nofp STATIC ${RM_CORE_SOURCES})
target_include_directories(remnant_core_nofp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(remnant_core_nofp PUBLIC remnant_wire_nofp)
target_compile_definitions(remnant_core_nofp PUBLIC RM_MAX_CHANNELS=${REMNANT_MAX_CHANNELS})
target_compile_options(remnant_core_nofp PRIVATE ${RM_CORE_WARNINGS})
if(CMAKE_C_COMPILER_ID STREQUAL "GNU" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_compile_options(remnant_core_nofp PRIVATE -mgeneral-regs-only)
endif()
set_target_properties(remnant_core_nofp PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
