# Firmware benchmarks: programs that print figures (not timed tests).
if(NOT TARGET rm_test_support)
  return()
endif()
add_executable(convergence convergence.c)
target_link_libraries(convergence PRIVATE rm_test_support)
set_target_properties(convergence PROPERTIES LINKER_LANGUAGE CXX)
