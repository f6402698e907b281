# Unit tests run by ctest: each part adds its own folder here.
foreach(part sim firmware can)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
