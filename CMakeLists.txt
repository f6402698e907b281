# One CMake project for everything C and C++: the wire contract generated from
# protocol/schema.toml, the sim plant (C++17 + Eigen), the firmware core (C11, fixed point) and
# its Linux port, the CMocka unit tests and the benchmarks.
# scikit-build-core (pyproject.toml) builds the same project with REMNANT_PYTHON=ON and
# REMNANT_PYTHON_ONLY=ON to produce the sim's Python extension (remnant._sim).
cmake_minimum_required(VERSION 3.20)
project(remnant LANGUAGES C CXX)

option(REMNANT_PYTHON "Build the nanobind Python extension of the sim" OFF)
option(REMNANT_PYTHON_ONLY "Build only what the Python package needs" OFF)
option(REMNANT_FIRMWARE_ONLY "firmware, its generator and the CAN-glue tests only: no Eigen, no sim" OFF)
if(REMNANT_FIRMWARE_ONLY AND (REMNANT_PYTHON OR REMNANT_PYTHON_ONLY))
  message(FATAL_ERROR "REMNANT_FIRMWARE_ONLY excludes REMNANT_PYTHON / REMNANT_PYTHON_ONLY (they need the sim)")
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(NOT REMNANT_FIRMWARE_ONLY)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  add_subdirectory(sim)
endif()

if(REMNANT_PYTHON)
  add_subdirectory(sim/python)
  # The CAN contract travels with the Python package (read by cantools at run time).
  install(FILES protocol/remnant.dbc DESTINATION remnant COMPONENT python OPTIONAL)
endif()

if(NOT REMNANT_PYTHON_ONLY)
  enable_testing()
  add_subdirectory(protocol)  # remnant_wire, before the firmware that links it
  add_subdirectory(firmware)
  # tests/unit reads REMNANT_FIRMWARE_ONLY: then only its can/ part (no sim, no firmware core tests)
  add_subdirectory(tests/unit)
  if(NOT REMNANT_FIRMWARE_ONLY)
    add_subdirectory(bench)
  endif()
endif()
