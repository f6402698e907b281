# The sim plant: Preisach operators, weights, remnant curve, batch plant, identification, C API.
# Every source under src/ belongs to the library (the update laws add src/laws.cpp).
file(GLOB REMNANT_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(remnant_sim STATIC ${REMNANT_SIM_SOURCES})
target_include_directories(remnant_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(remnant_sim PUBLIC Eigen3::Eigen)
set_target_properties(remnant_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
# -O2 even in Debug builds: the oracle runs O(N) per sample and the tests use n up to 1000.
target_compile_options(remnant_sim PRIVATE -O2 -Wall -Wextra)
