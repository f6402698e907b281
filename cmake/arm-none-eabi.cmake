# CMake toolchain for bare-metal Cortex-M with Debian's arm-none-eabi-gcc (gcc-arm-none-eabi,
# libnewlib-arm-none-eabi). Pick the core with -DREMNANT_MCU_CPU=:
#   cortex-m3      (default) ARMv7-M, no FPU:      -mfloat-abi=soft
#   cortex-m0plus  ARMv6-M, no FPU, no divider:    -mfloat-abi=soft
#   cortex-m7      ARMv7E-M, double-precision FPU: -mfpu=fpv5-d16 -mfloat-abi=hard
# The firmware uses no floating point on any of them (tests/mcu/check_nofp checks the linked
# image); the M7 build still uses the hard-float ABI so it links with an application that does.
# Usage: cmake -S tests/mcu -B build-mcu-m7 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake
#              -DREMNANT_MCU_CPU=cortex-m7
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(REMNANT_MCU_CPU "cortex-m3" CACHE STRING "Cortex-M core: cortex-m3, cortex-m0plus or cortex-m7")
set_property(CACHE REMNANT_MCU_CPU PROPERTY STRINGS cortex-m3 cortex-m0plus cortex-m7)
# try_compile runs this file again in a fresh project: hand the choice on.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES REMNANT_MCU_CPU)

if(REMNANT_MCU_CPU STREQUAL "cortex-m7")
  set(RM_MCU_FLAGS "-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard")
elseif(REMNANT_MCU_CPU STREQUAL "cortex-m3" OR REMNANT_MCU_CPU STREQUAL "cortex-m0plus")
  set(RM_MCU_FLAGS "-mcpu=${REMNANT_MCU_CPU} -mthumb -mfloat-abi=soft")
else()
  message(FATAL_ERROR "REMNANT_MCU_CPU=${REMNANT_MCU_CPU}: use cortex-m3, cortex-m0plus or cortex-m7")
endif()

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_AR arm-none-eabi-ar)
set(CMAKE_RANLIB arm-none-eabi-ranlib)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_SIZE arm-none-eabi-size)
set(CMAKE_NM arm-none-eabi-nm)
set(CMAKE_OBJDUMP arm-none-eabi-objdump)

# Sections per function / object so --gc-sections keeps only what an image uses.
set(CMAKE_C_FLAGS_INIT "${RM_MCU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_ASM_FLAGS_INIT "${RM_MCU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${RM_MCU_FLAGS} -Wl,--gc-sections")
# No host executables can run: test the compiler with a static library.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
