# remnant_can: the portable glue between CAN frames and the core (no I/O, no heap, no float).
# The frame layouts are the generated integer codec remnant_wire (protocol/CMakeLists.txt runs
# protocol/gen.py into the build tree). Added by firmware/CMakeLists.txt before the ports and
# the unit tests that link it.
set(RM_CAN_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)

# remnant_can links remnant_core (RM_MAX_CHANNELS = REMNANT_MAX_CHANNELS); remnant_can_1024 the
# 1024-channel core (for the glue's tests at the largest node).
foreach(v IN ITEMS "remnant_can;remnant_core" "remnant_can_1024;remnant_core_1024")
  list(GET v 0 name)
  list(GET v 1 core)
  add_library(${name} STATIC
    ${CMAKE_CURRENT_LIST_DIR}/src/auth.c
    ${CMAKE_CURRENT_LIST_DIR}/src/cmac.c
    ${CMAKE_CURRENT_LIST_DIR}/src/glue.c
    ${CMAKE_CURRENT_LIST_DIR}/src/ids.c
    ${CMAKE_CURRENT_LIST_DIR}/src/queue.c
    ${CMAKE_CURRENT_LIST_DIR}/src/rx.c
    ${CMAKE_CURRENT_LIST_DIR}/src/tx.c)
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_LIST_DIR}/include)
  target_link_libraries(${name} PUBLIC ${core} remnant_wire)
  target_compile_options(${name} PRIVATE ${RM_CAN_WARNINGS})
  set_target_properties(${name} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endforeach()
