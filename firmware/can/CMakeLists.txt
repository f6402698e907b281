# remnant_can: the portable glue between CAN frames and the core (no I/O, no heap, no float).
# The frame layouts are the generated integer codec remnant_wire (protocol/CMakeLists.txt runs
# protocol/gen.py into the build tree). Added by firmware/CMakeLists.txt before the ports and
# the unit tests that link it.
set(RM_CAN_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)

add_library(remnant_can STATIC
  ${CMAKE_CURRENT_LIST_DIR}/src/glue.c
  ${CMAKE_CURRENT_LIST_DIR}/src/queue.c
  ${CMAKE_CURRENT_LIST_DIR}/src/rx.c
  ${CMAKE_CURRENT_LIST_DIR}/src/tx.c)
target_include_directories(remnant_can PUBLIC ${CMAKE_CURRENT_LIST_DIR}/include)
target_link_libraries(remnant_can PUBLIC remnant_core remnant_wire)
target_compile_options(remnant_can PRIVATE ${RM_CAN_WARNINGS})
set_target_properties(remnant_can PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
