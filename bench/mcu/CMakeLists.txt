# bench-mcu-<N>: instructions per channel per iteration on the emulated Cortex-M (bench.c),
# N = 256 and 1024 channels; run by bench/mcu/run. Added by tests/mcu/CMakeLists.txt (cross).
foreach(n 256 1024)
  if(TARGET rm_fw_${n})
    rm_mps2_image(bench-mcu-${n} ${CMAKE_CURRENT_LIST_DIR}/bench.c ${RM_TOY_PLANT})
    target_link_libraries(bench-mcu-${n} PRIVATE rm_fw_${n} rm_vec_out)
  endif()
endforeach()
