# bench-mcu-<N>: instructions per channel per iteration on the emulated Cortex-M (bench.c),
# N = 256 and 1024 channels; run by bench/mcu/run. Added by tests/mcu/CMakeLists.txt (cross).
# bench-mcu-<N>-o2: the same with core and glue compiled -O2 (rm_fw_<N> is the build type's,
# MinSizeRel: -Os, what the memory report measures): the speed a port gets from its hot path
# built for speed.
foreach(n 256 1024)
  if(TARGET rm_fw_${n})
    rm_mps2_image(bench-mcu-${n} ${CMAKE_CURRENT_LIST_DIR}/bench.c ${RM_TOY_PLANT})
    target_link_libraries(bench-mcu-${n} PRIVATE rm_fw_${n} rm_vec_out)
    add_library(rm_fw_${n}_o2 STATIC ${RM_MCU_FW_SOURCES})
    get_target_property(_inc rm_fw_${n} INCLUDE_DIRECTORIES)
    target_include_directories(rm_fw_${n}_o2 PUBLIC ${_inc})
    target_compile_definitions(rm_fw_${n}_o2 PUBLIC RM_MAX_CHANNELS=${n})
    target_link_libraries(rm_fw_${n}_o2 PUBLIC remnant_wire)
    target_compile_options(rm_fw_${n}_o2 PRIVATE ${RM_MCU_WARNINGS} -O2)
    rm_mps2_image(bench-mcu-${n}-o2 ${CMAKE_CURRENT_LIST_DIR}/bench.c ${RM_TOY_PLANT})
    target_link_libraries(bench-mcu-${n}-o2 PRIVATE rm_fw_${n}_o2 rm_vec_out)
  endif()
endforeach()
