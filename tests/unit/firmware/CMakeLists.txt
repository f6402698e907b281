# CMocka unit tests of the firmware core (ctest). The sim plant (remnant_sim, C++) is the oracle
# where a test needs one, so those executables link as C++.
# support.c (blob writer, double reference, plant harness) is also used by bench/firmware.
add_library(rm_test_support STATIC support.c)
target_include_directories(rm_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rm_test_support PUBLIC remnant_core remnant_sim m)
target_compile_options(rm_test_support PRIVATE -Wall -Wextra -Wshadow -Werror)

find_library(CMOCKA_LIB cmocka)
if(NOT CMOCKA_LIB)
  message(WARNING "cmocka not found: firmware unit tests are not built")
  return()
endif()

foreach(t fixed table model law core param)
  add_executable(test_fw_${t} test_${t}.c)
  target_link_libraries(test_fw_${t} PRIVATE rm_test_support ${CMOCKA_LIB})
  target_compile_options(test_fw_${t} PRIVATE -Wall -Wextra -Wshadow -Werror)
  set_target_properties(test_fw_${t} PROPERTIES LINKER_LANGUAGE CXX)
  add_test(NAME firmware_${t} COMMAND test_fw_${t})
endforeach()
