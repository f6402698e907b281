# CMocka unit tests of the firmware core (ctest). The sim plant (remnant_sim, C++) is the oracle
# where a test needs one, so those executables link as C++.
# support.c (blob writer, double reference, plant harness) is also used by bench/firmware.
# rm_test_support links remnant_core (RM_MAX_CHANNELS = REMNANT_MAX_CHANNELS), rm_test_support_1024
# the 1024-channel core.
foreach(v IN ITEMS "rm_test_support;remnant_core" "rm_test_support_1024;remnant_core_1024")
  list(GET v 0 name)
  list(GET v 1 core)
  add_library(${name} STATIC support.c)
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${core} remnant_sim m)
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wshadow -Werror)
endforeach()

find_library(CMOCKA_LIB cmocka)
if(NOT CMOCKA_LIB)
  message(WARNING "cmocka not found: firmware unit tests are not built")
  return()
endif()

foreach(t fixed table model law core param hold learn mirror)
  add_executable(test_fw_${t} test_${t}.c)
  target_link_libraries(test_fw_${t} PRIVATE rm_test_support ${CMOCKA_LIB})
  target_compile_options(test_fw_${t} PRIVATE -Wall -Wextra -Wshadow -Werror)
  set_target_properties(test_fw_${t} PROPERTIES LINKER_LANGUAGE CXX)
  add_test(NAME firmware_${t} COMMAND test_fw_${t})
endforeach()
# again at the largest node: the suites whose code depends on RM_MAX_CHANNELS (the node's arrays
# and indexes); fixed, table, model and law do not use it.
foreach(t core param)
  add_executable(test_fw_${t}_1024 test_${t}.c)
  target_link_libraries(test_fw_${t}_1024 PRIVATE rm_test_support_1024 ${CMOCKA_LIB})
  target_compile_options(test_fw_${t}_1024 PRIVATE -Wall -Wextra -Wshadow -Werror)
  set_target_properties(test_fw_${t}_1024 PROPERTIES LINKER_LANGUAGE CXX)
  add_test(NAME firmware_${t}_1024 COMMAND test_fw_${t}_1024)
endforeach()
# the differential test of the double and fixed-point laws (issue 9 item 5)
add_executable(test_fw_law_twins test_law_twins.cpp)
target_link_libraries(test_fw_law_twins PRIVATE rm_test_support)
target_compile_options(test_fw_law_twins PRIVATE -Wall -Wextra -Werror)
add_test(NAME firmware_law_twins COMMAND test_fw_law_twins)
