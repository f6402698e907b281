# install + export of the firmware, so an MCU (or host) project builds on it with
#   find_package(remnant_firmware REQUIRED)
#   target_link_libraries(app PRIVATE remnant::can)   # glue -> core -> wire codec
# Targets (namespace remnant::): wire (the generated integer codec), core (the controller core,
# RM_MAX_CHANNELS = REMNANT_MAX_CHANNELS of this build, a PUBLIC definition), can (the CAN glue).
# Also the port contract (include/remnant/port.h) and its main-loop step as a source to compile
# in the port (share/remnant/port/service.c: it is the port's code, built with its flags).
# Installed by `cmake --install <build> --prefix <p>` (components firmware + wire); the package
# files go to <p>/lib/cmake/remnant_firmware. Included by firmware/CMakeLists.txt after the
# targets exist; the include paths of the targets are given build / install forms here.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(RM_FW_DIR ${CMAKE_CURRENT_LIST_DIR}/../firmware)
get_filename_component(RM_FW_DIR ${RM_FW_DIR} ABSOLUTE)
# the targets' include directories point into the source tree: an export needs the installed form
set_target_properties(remnant_core PROPERTIES EXPORT_NAME core INTERFACE_INCLUDE_DIRECTORIES
  "$<BUILD_INTERFACE:${RM_FW_DIR}/core/include>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
set_target_properties(remnant_can PROPERTIES EXPORT_NAME can INTERFACE_INCLUDE_DIRECTORIES
  "$<BUILD_INTERFACE:${RM_FW_DIR}/can/include>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
set_target_properties(remnant_wire PROPERTIES EXPORT_NAME wire)

install(TARGETS remnant_wire remnant_core remnant_can EXPORT remnant_firmware_targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT firmware
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${RM_FW_DIR}/core/include/ ${RM_FW_DIR}/can/include/ ${RM_FW_DIR}/port/include/
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT firmware FILES_MATCHING PATTERN "*.h")
install(FILES ${RM_FW_DIR}/port/service.c DESTINATION ${CMAKE_INSTALL_DATADIR}/remnant/port
        COMPONENT firmware)

set(RM_FW_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/remnant_firmware)
install(EXPORT remnant_firmware_targets NAMESPACE remnant:: FILE remnant_firmware_targets.cmake
        DESTINATION ${RM_FW_CMAKE_DIR} COMPONENT firmware)
set(RM_FW_PORT_SERVICE_REL ${CMAKE_INSTALL_DATADIR}/remnant/port/service.c)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/remnant_firmwareConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/remnant_firmwareConfig.cmake
  INSTALL_DESTINATION ${RM_FW_CMAKE_DIR} PATH_VARS RM_FW_PORT_SERVICE_REL)
# the version is the wire protocol's: a consumer asks for the protocol it speaks
# ([protocol] version = N, the schema's first `version =` line)
file(STRINGS ${RM_FW_DIR}/../protocol/schema.toml _rm_pv REGEX "^version *= *[0-9]+" LIMIT_COUNT 1)
string(REGEX REPLACE "^version *= *([0-9]+).*" "\\1" RM_FW_PROTOCOL_VERSION "${_rm_pv}")
if(NOT RM_FW_PROTOCOL_VERSION MATCHES "^[0-9]+$")
  message(FATAL_ERROR "protocol/schema.toml: no [protocol] version line (the package version)")
endif()
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/remnant_firmwareConfigVersion.cmake
  VERSION ${RM_FW_PROTOCOL_VERSION} COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/remnant_firmwareConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/remnant_firmwareConfigVersion.cmake
        DESTINATION ${RM_FW_CMAKE_DIR} COMPONENT firmware)
