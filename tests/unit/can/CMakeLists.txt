# CMocka tests of firmware/can (the CAN glue), linked with the real core and the generated codec;
# no port sources (the default table is the core's rm_table_build_uniform).
find_library(CMOCKA_LIBRARY cmocka REQUIRED)
find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)

# test_can_glue: RM_MAX_CHANNELS = REMNANT_MAX_CHANNELS; test_can_glue_1024: the largest node.
foreach(v IN ITEMS "test_can_glue;remnant_can;can_glue" "test_can_glue_1024;remnant_can_1024;can_glue_1024")
  list(GET v 0 exe)
  list(GET v 1 lib)
  list(GET v 2 name)
  add_executable(${exe} test_glue.c)
  target_include_directories(${exe} PRIVATE ${CMOCKA_INCLUDE_DIR})
  target_link_libraries(${exe} PRIVATE ${lib} remnant_wire ${CMOCKA_LIBRARY})
  target_compile_options(${exe} PRIVATE -Wall -Wextra -Wshadow -Werror)
  set_target_properties(${exe} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  add_test(NAME ${name} COMMAND ${exe})
endforeach()

# test_can_cmac: AES-128 / AES-CMAC against FIPS-197, RFC 4493 and the host's signer
add_executable(test_can_cmac test_cmac.c)
target_include_directories(test_can_cmac PRIVATE ${CMOCKA_INCLUDE_DIR})
target_link_libraries(test_can_cmac PRIVATE remnant_can ${CMOCKA_LIBRARY})
target_compile_options(test_can_cmac PRIVATE -Wall -Wextra -Wshadow -Wconversion -Werror)
set_target_properties(test_can_cmac PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
add_test(NAME can_cmac COMMAND test_can_cmac)
