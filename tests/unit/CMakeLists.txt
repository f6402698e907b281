# Unit tests run by ctest: each part adds its own folder here. A firmware-only build
# (REMNANT_FIRMWARE_ONLY) has no sim, so only the CAN glue's tests (core + glue + codec) run;
# the firmware core's tests use the sim plant as their oracle.
if(REMNANT_FIRMWARE_ONLY)
  set(RM_UNIT_PARTS can)
else()
  set(RM_UNIT_PARTS sim firmware can)
endif()
foreach(part ${RM_UNIT_PARTS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
