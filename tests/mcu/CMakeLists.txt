# The firmware (core + CAN glue + generated wire codec) built on its own, for a Cortex-M with
# cmake/arm-none-eabi.cmake or natively for the host, at several channel counts at once.
#   cmake -S tests/mcu -B build-mcu/cortex-m7 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake \
#         -DREMNANT_MCU_CPU=cortex-m7
#   cmake -S tests/mcu -B build-mcu/host            (the same vector program for the host)
# scripts/mcu-test drives it (no-floating-point check, emulated runs, memory report).
# A separate project (not part of the main tree) so a cross build needs none of the host parts
# (sim, Linux port, CMocka); it compiles the core's and glue's sources itself, once per
# RM_MAX_CHANNELS value: rm_fw_<N>.
cmake_minimum_required(VERSION 3.20)
project(remnant_mcu LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE MinSizeRel)  # what an MCU image is built with; the memory report uses it
endif()

get_filename_component(RM_ROOT ${CMAKE_CURRENT_LIST_DIR}/../.. ABSOLUTE)
set(REMNANT_MCU_CHANNELS "64;256;1024" CACHE STRING "RM_MAX_CHANNELS values to build (rm_fw_<N>)")
set(RM_MCU_VECTOR_CHANNELS 256)  # the vector program's build (default RM_MAX_CHANNELS)
list(FIND REMNANT_MCU_CHANNELS ${RM_MCU_VECTOR_CHANNELS} _i)
if(_i LESS 0)
  list(APPEND REMNANT_MCU_CHANNELS ${RM_MCU_VECTOR_CHANNELS})
endif()

# The wire codec: protocol/ as in the main tree (gen.py, or REMNANT_WIRE_DIR pre-generated).
add_subdirectory(${RM_ROOT}/protocol protocol)

set(RM_MCU_WARNINGS -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)
# Every source of the core and of the glue (a new law file is picked up).
file(GLOB RM_MCU_FW_SOURCES CONFIGURE_DEPENDS
     ${RM_ROOT}/firmware/core/src/*.c ${RM_ROOT}/firmware/can/src/*.c)

foreach(n ${REMNANT_MCU_CHANNELS})
  add_library(rm_fw_${n} STATIC ${RM_MCU_FW_SOURCES})
  target_include_directories(rm_fw_${n} PUBLIC
    ${RM_ROOT}/firmware/core/include ${RM_ROOT}/firmware/can/include ${RM_ROOT}/firmware/port/include)
  target_compile_definitions(rm_fw_${n} PUBLIC RM_MAX_CHANNELS=${n})
  target_link_libraries(rm_fw_${n} PUBLIC remnant_wire)
  target_compile_options(rm_fw_${n} PRIVATE ${RM_MCU_WARNINGS})
endforeach()

add_library(rm_vec_out STATIC vec_out.c)
target_include_directories(rm_vec_out PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_compile_options(rm_vec_out PRIVATE ${RM_MCU_WARNINGS})
# The toy plant of the vector and bench programs: compiled into each (it needs their
# RM_MAX_CHANNELS, from rm_fw_<N>).
set(RM_TOY_PLANT ${CMAKE_CURRENT_LIST_DIR}/toy_plant.c)

if(CMAKE_CROSSCOMPILING)
  # Images for the emulated mps2 board: semihosting start-up, no newlib start files (and no
  # printf: it would bring floating-point code), libc only for memcpy / memset.
  set(RM_MCU_DIR ${CMAKE_CURRENT_LIST_DIR})  # the function below runs from other folders too
  set(RM_MPS2_LD ${RM_MCU_DIR}/mps2/mps2.ld)
  function(rm_mps2_image name)
    add_executable(${name} ${ARGN} ${RM_MCU_DIR}/mps2/semihost.c)
    set_target_properties(${name} PROPERTIES SUFFIX .elf LINK_DEPENDS ${RM_MPS2_LD})
    target_compile_options(${name} PRIVATE ${RM_MCU_WARNINGS})
    target_link_options(${name} PRIVATE -nostartfiles -T${RM_MPS2_LD} -Wl,-Map=${name}.map
                        --specs=nosys.specs)
  endfunction()
  rm_mps2_image(vectors vectors.c ${RM_TOY_PLANT})
  target_link_libraries(vectors PRIVATE rm_fw_${RM_MCU_VECTOR_CHANNELS} rm_vec_out)
  # The negative control of check_nofp: an image that does use floating point.
  rm_mps2_image(fp_probe fp_probe.c)
  target_link_libraries(fp_probe PRIVATE rm_vec_out)
else()
  add_executable(vectors vectors.c vec_out_host.c ${RM_TOY_PLANT})
  target_link_libraries(vectors PRIVATE rm_fw_${RM_MCU_VECTOR_CHANNELS} rm_vec_out)
  target_compile_options(vectors PRIVATE ${RM_MCU_WARNINGS})
endif()

# The STM32H7 FDCAN port skeleton, one image per channel count (the memory report's images).
if(CMAKE_CROSSCOMPILING)
  add_subdirectory(${RM_ROOT}/firmware/port/stm32h7-fdcan port-stm32h7-fdcan)
endif()

# The instruction-count bench (bench/mcu), on the emulated board.
if(CMAKE_CROSSCOMPILING AND EXISTS ${RM_ROOT}/bench/mcu/CMakeLists.txt)
  add_subdirectory(${RM_ROOT}/bench/mcu bench-mcu)
endif()
