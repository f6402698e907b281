# CMocka test of the sim's C API (remnant/sim_c.h): a C program linking the C++ library.
find_library(CMOCKA_LIB cmocka)
find_path(CMOCKA_INCLUDE_DIR cmocka.h)
if(NOT CMOCKA_LIB OR NOT CMOCKA_INCLUDE_DIR)
  message(WARNING "cmocka not found: the sim C API test is not built")
  return()
endif()

add_executable(test_sim_c_api test_sim_c_api.c)
target_include_directories(test_sim_c_api PRIVATE ${CMOCKA_INCLUDE_DIR})
target_link_libraries(test_sim_c_api PRIVATE remnant_sim ${CMOCKA_LIB} m)
target_compile_options(test_sim_c_api PRIVATE -Wall -Wextra -Wshadow -Werror)
# remnant_sim is C++: link with the C++ driver so libstdc++ comes along.
set_target_properties(test_sim_c_api PROPERTIES LINKER_LANGUAGE CXX C_STANDARD 11 C_STANDARD_REQUIRED ON)
add_test(NAME sim_c_api COMMAND test_sim_c_api)

# The C++ core, without Python.
add_executable(test_sim_core test_sim_core.cpp)
target_include_directories(test_sim_core PRIVATE ${CMOCKA_INCLUDE_DIR})
target_link_libraries(test_sim_core PRIVATE remnant_sim ${CMOCKA_LIB})
target_compile_options(test_sim_core PRIVATE -Wall -Wextra -Wshadow -Werror)
add_test(NAME sim_core COMMAND test_sim_core)
