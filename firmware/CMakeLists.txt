# Firmware: the portable core (core/) and the ports (port/<target>/).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/core/CMakeLists.txt)
  add_subdirectory(core)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/port/linux/CMakeLists.txt AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  add_subdirectory(port/linux)
endif()
