# Firmware: the portable core (core/), the portable CAN glue (can/), the port contract
# (port/include/remnant/port.h) with its blank template (port/template/, built everywhere so the
# contract stays compilable) and the ports (port/<target>/). The wire codec (remnant_wire) comes
# from protocol/, added before this folder.
add_subdirectory(core)
add_subdirectory(can)
add_subdirectory(port/template)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  add_subdirectory(port/linux)
endif()
# install + export (find_package(remnant_firmware)): core, glue, wire codec, port contract
include(${PROJECT_SOURCE_DIR}/cmake/remnant_firmware_install.cmake)
