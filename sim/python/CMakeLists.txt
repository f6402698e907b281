# The Python extension remnant._sim (nanobind). Each sim/python/*.cpp binds one concept;
# module.cpp assembles them.
find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

file(GLOB REMNANT_SIM_BINDINGS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
nanobind_add_module(_sim NB_STATIC ${REMNANT_SIM_BINDINGS})
target_link_libraries(_sim PRIVATE remnant_sim)
install(TARGETS _sim LIBRARY DESTINATION remnant COMPONENT python)
