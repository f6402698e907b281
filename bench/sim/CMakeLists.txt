# Sim benchmarks: print figures (ns per sample, segments per second), never assert timings.
foreach(b bench_operator bench_batch_plant)
  add_executable(${b} ${b}.cpp)
  target_link_libraries(${b} PRIVATE remnant_sim)
  target_compile_options(${b} PRIVATE -O2 -Wall -Wextra)
endforeach()
