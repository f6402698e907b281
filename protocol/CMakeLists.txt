# The wire contract: protocol/gen.py turns schema.toml into the C wire header and integer codec
# (not committed: generated here at build time) and the LCM telemetry types.
# remnant_wire: static library of the codec, include dir PUBLIC; same warnings as the firmware.
# `cmake --install` hands header, source and schema to an MCU project (include/,
# share/remnant/protocol/).
# REMNANT_WIRE_DIR: the prefix of an earlier `cmake --install <build> --component wire`
# (include/remnant_wire.h, share/remnant/protocol/remnant_wire.c): a build that needs no Python
# (an MCU project, a firmware-only build on a machine without Python 3.11).
set(REMNANT_WIRE_DIR "" CACHE PATH "pre-generated wire codec (install prefix); empty: generate with Python")

set(RM_WIRE_GEN ${CMAKE_CURRENT_SOURCE_DIR}/gen.py)
set(RM_WIRE_SCHEMA ${CMAKE_CURRENT_SOURCE_DIR}/schema.toml)
set(RM_WIRE_OUT ${CMAKE_BINARY_DIR}/protocol)
if(REMNANT_WIRE_DIR)
  set(RM_WIRE_HEADER ${REMNANT_WIRE_DIR}/include/remnant_wire.h)
  set(RM_WIRE_SOURCE ${REMNANT_WIRE_DIR}/share/remnant/protocol/remnant_wire.c)
  foreach(f ${RM_WIRE_HEADER} ${RM_WIRE_SOURCE})
    if(NOT EXISTS ${f})
      message(FATAL_ERROR "REMNANT_WIRE_DIR=${REMNANT_WIRE_DIR}: ${f} missing (make it with "
                          "`cmake --install <build> --prefix <dir> --component wire`)")
    endif()
  endforeach()
  file(COPY ${RM_WIRE_HEADER} DESTINATION ${RM_WIRE_OUT}/include)
  set(RM_WIRE_HEADER ${RM_WIRE_OUT}/include/remnant_wire.h)
  add_custom_target(remnant_wire_sources)
else()
  find_package(Python3 3.11 COMPONENTS Interpreter)  # tomllib
  if(NOT Python3_FOUND)
    message(FATAL_ERROR "protocol/gen.py needs Python >= 3.11 (standard library only); without "
                        "it, point REMNANT_WIRE_DIR at an installed wire codec")
  endif()
  set(RM_WIRE_HEADER ${RM_WIRE_OUT}/include/remnant_wire.h)
  set(RM_WIRE_SOURCE ${RM_WIRE_OUT}/src/remnant_wire.c)
  add_custom_command(
    OUTPUT ${RM_WIRE_HEADER} ${RM_WIRE_SOURCE}
    COMMAND Python3::Interpreter ${RM_WIRE_GEN} --schema ${RM_WIRE_SCHEMA} --c-dir ${RM_WIRE_OUT}
    DEPENDS ${RM_WIRE_GEN} ${RM_WIRE_SCHEMA}
    COMMENT "protocol/gen.py: remnant_wire.h, remnant_wire.c"
    VERBATIM)
  # One target owns the generation, so the two libraries below never run it twice in parallel.
  add_custom_target(remnant_wire_sources DEPENDS ${RM_WIRE_HEADER} ${RM_WIRE_SOURCE})
endif()

if(NOT REMNANT_WIRE_DIR)
  # The LCM telemetry types (package remnant_lcm), one .lcm per type; a stamp because their names
  # come from the schema.
  set(RM_WIRE_LCM_DIR ${RM_WIRE_OUT}/lcm)
  add_custom_command(
    OUTPUT ${RM_WIRE_OUT}/lcm.stamp
    COMMAND Python3::Interpreter ${RM_WIRE_GEN} --schema ${RM_WIRE_SCHEMA} --lcm-dir ${RM_WIRE_LCM_DIR}
    COMMAND ${CMAKE_COMMAND} -E touch ${RM_WIRE_OUT}/lcm.stamp
    DEPENDS ${RM_WIRE_GEN} ${RM_WIRE_SCHEMA}
    COMMENT "protocol/gen.py: LCM types in protocol/lcm"
    VERBATIM)
  add_custom_target(remnant_lcm_types ALL DEPENDS ${RM_WIRE_OUT}/lcm.stamp)
endif()

set(RM_WIRE_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)

add_library(remnant_wire STATIC ${RM_WIRE_SOURCE} ${RM_WIRE_HEADER})
target_include_directories(remnant_wire PUBLIC
  $<BUILD_INTERFACE:${RM_WIRE_OUT}/include>
  $<INSTALL_INTERFACE:include>)
target_compile_options(remnant_wire PRIVATE ${RM_WIRE_WARNINGS})
add_dependencies(remnant_wire remnant_wire_sources)
set_target_properties(remnant_wire PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

install(FILES ${RM_WIRE_HEADER} DESTINATION include COMPONENT wire)
install(FILES ${RM_WIRE_SOURCE} ${RM_WIRE_SCHEMA} ${CMAKE_CURRENT_SOURCE_DIR}/remnant.dbc
        DESTINATION share/remnant/protocol COMPONENT wire)
if(NOT REMNANT_WIRE_DIR)
  install(DIRECTORY ${RM_WIRE_LCM_DIR}/ DESTINATION share/remnant/protocol/lcm COMPONENT wire)
endif()
install(TARGETS remnant_wire ARCHIVE DESTINATION lib COMPONENT wire)

# remnant_wire_nofp: the same codec with -mgeneral-regs-only (x86-64 gcc), so a floating-point
# use in the generated C is a build error; part of `all`.
add_library(remnant_wire_nofp STATIC ${RM_WIRE_SOURCE})
target_include_directories(remnant_wire_nofp PUBLIC ${RM_WIRE_OUT}/include)
target_compile_options(remnant_wire_nofp PRIVATE ${RM_WIRE_WARNINGS})
add_dependencies(remnant_wire_nofp remnant_wire_sources)
if(CMAKE_C_COMPILER_ID STREQUAL "GNU" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_compile_options(remnant_wire_nofp PRIVATE -mgeneral-regs-only)
endif()
set_target_properties(remnant_wire_nofp PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
