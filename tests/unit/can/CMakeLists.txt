# CMocka tests of firmware/can (the CAN glue), linked with the real core and the generated codec;
# no port sources (the default table is the core's rm_table_build_uniform).
find_library(CMOCKA_LIBRARY cmocka REQUIRED)
find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)

add_executable(test_can_glue test_glue.c)
target_include_directories(test_can_glue PRIVATE ${CMOCKA_INCLUDE_DIR})
target_link_libraries(test_can_glue PRIVATE remnant_can remnant_core remnant_wire ${CMOCKA_LIBRARY})
target_compile_options(test_can_glue PRIVATE -Wall -Wextra -Wshadow -Werror)
set_target_properties(test_can_glue PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
add_test(NAME can_glue COMMAND test_can_glue)
