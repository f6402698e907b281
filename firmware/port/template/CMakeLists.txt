# remnant-port-template: the blank port (stubs + main-loop skeleton) built like a real port,
# with -Werror, so the port contract (firmware/port/include/remnant/port.h) stays compilable.
add_executable(remnant-port-template port_template.c ../service.c)
target_include_directories(remnant-port-template PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../include)
target_link_libraries(remnant-port-template PRIVATE remnant_can remnant_core)
target_compile_options(remnant-port-template PRIVATE -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)
set_target_properties(remnant-port-template PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
# The skeleton runs to completion with the stubs (start, heartbeats, shutdown reaches stopped).
add_test(NAME port_template COMMAND remnant-port-template)
