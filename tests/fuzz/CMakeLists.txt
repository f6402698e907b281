# libFuzzer targets of the firmware: a CMake project of its own (clang only), built by
# scripts/fuzz and bench/fuzz/run-long:
#   cmake -S tests/fuzz -B build-fuzz -G Ninja -DCMAKE_C_COMPILER=clang
# It adds the real wire codec (protocol/), core and CAN glue (firmware/) with their own
# CMakeLists, so the sources and their warnings are exactly the firmware's; everything is built
# with -fsanitize=fuzzer-no-link,address,undefined (coverage + sanitizers), the harnesses link
# libFuzzer. Any sanitizer report or invariant violation aborts = a finding.
cmake_minimum_required(VERSION 3.20)
project(remnant_fuzz LANGUAGES C)

if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): -DCMAKE_C_COMPILER=clang")
endif()
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# NDEBUG off: the firmware's asserts (if any) count as findings too.
string(REPLACE "-DNDEBUG" "" CMAKE_C_FLAGS_RELWITHDEBINFO "${CMAKE_C_FLAGS_RELWITHDEBINFO}")
set(RM_FUZZ_SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
add_compile_options(-fsanitize=fuzzer-no-link ${RM_FUZZ_SAN})

get_filename_component(RM_TREE ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
# Another copy of the tree's protocol/ and firmware/ (e.g. with a proposed fix applied) can be
# fuzzed with the same harnesses: -DREMNANT_FUZZ_SOURCE=/path/to/tree.
set(REMNANT_FUZZ_SOURCE "${RM_TREE}" CACHE PATH "tree whose protocol/ and firmware/ are fuzzed")
set(RM_ROOT ${REMNANT_FUZZ_SOURCE})
add_subdirectory(${RM_ROOT}/protocol protocol)
add_subdirectory(${RM_ROOT}/firmware/core core)
add_subdirectory(${RM_ROOT}/firmware/can can)

set(RM_FUZZ_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Werror)
foreach(t glue table)
  add_executable(fuzz_${t} fuzz_${t}.c frame_check.c)
  target_link_libraries(fuzz_${t} PRIVATE remnant_can remnant_core remnant_wire)
  target_compile_options(fuzz_${t} PRIVATE ${RM_FUZZ_WARNINGS})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer ${RM_FUZZ_SAN})
endforeach()
