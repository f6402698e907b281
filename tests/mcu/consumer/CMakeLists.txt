# A tiny project that consumes an installed remnant firmware the way an MCU project would:
#   cmake -S tests/mcu/consumer -B <dir> -DCMAKE_PREFIX_PATH=<install prefix>
# (scripts/mcu-test installs a firmware-only build and builds and runs this against it). It
# compiles the port's main-loop step from the package (remnant_firmware_PORT_SERVICE) too.
cmake_minimum_required(VERSION 3.20)
project(remnant_consumer LANGUAGES C)
find_package(remnant_firmware 2 REQUIRED)
add_executable(consumer main.c ${remnant_firmware_PORT_SERVICE})
target_link_libraries(consumer PRIVATE remnant::can)
target_compile_definitions(consumer PRIVATE CONSUMER_MAX_CHANNELS=${remnant_firmware_MAX_CHANNELS})
target_compile_options(consumer PRIVATE -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)
set_target_properties(consumer PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
