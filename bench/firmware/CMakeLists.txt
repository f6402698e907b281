# Firmware benchmarks: programs that print figures (not timed tests).
#   convergence       the fixed-point core on the paper plant (the main job prints it)
#   accuracy          fixed-point model vs double reference, RAM per channel, table bytes
#   callgrind_driver  workload for callgrind.sh (instructions per call)
#   hold              holding under noise, every law (issue 9 item 3)
#   learn             learning each channel's curve: mismatches, consecutive shapes (issue 9 item 4)
if(NOT TARGET rm_test_support)
  return()
endif()
foreach(b convergence accuracy callgrind_driver hold learn)
  add_executable(${b} ${b}.c)
  if(b STREQUAL "callgrind_driver") # also a node behind the glue, up to 1024 channels
    target_link_libraries(${b} PRIVATE rm_test_support_1024 remnant_can_1024)
  else()
    target_link_libraries(${b} PRIVATE rm_test_support)
  endif()
  target_compile_options(${b} PRIVATE -Wall -Wextra -Werror)
  set_target_properties(${b} PROPERTIES LINKER_LANGUAGE CXX)
endforeach()
