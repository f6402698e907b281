# remnant-stm32h7-fdcan-<N>: the STM32H7 FDCAN port skeleton linked for the core built with
# RM_MAX_CHANNELS = N (rm_fw_<N>), one image per N. Added by tests/mcu/CMakeLists.txt (the
# cross build: cmake/arm-none-eabi.cmake); an application project compiles the same four files
# (and firmware/port/service.c, the main-loop pass) with its own core build. -Werror like the firmware.
set(RM_H7_LD ${CMAKE_CURRENT_LIST_DIR}/stm32h743.ld)
foreach(n ${REMNANT_MCU_CHANNELS})
  set(t remnant-stm32h7-fdcan-${n})
  add_executable(${t} ${CMAKE_CURRENT_LIST_DIR}/main.c ${CMAKE_CURRENT_LIST_DIR}/port_stm32h7.c
                      ${CMAKE_CURRENT_LIST_DIR}/startup.c ${CMAKE_CURRENT_LIST_DIR}/../service.c)
  set_target_properties(${t} PROPERTIES SUFFIX .elf LINK_DEPENDS ${RM_H7_LD})
  target_link_libraries(${t} PRIVATE rm_fw_${n})
  target_compile_options(${t} PRIVATE -Wall -Wextra -Wconversion -Wshadow -Wpedantic -Werror)
  target_link_options(${t} PRIVATE -nostartfiles -T${RM_H7_LD} --specs=nosys.specs -Wl,-Map=${t}.map)
endforeach()
