# Benchmarks: programs that print figures (never timed unit tests). Each part adds its folder.
foreach(part sim firmware)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
