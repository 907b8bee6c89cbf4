# The native OMPL runner of benchmarks/ompl_native.py (optional; never part of derrt).
# Needs OMPL's headers and library: on Debian/Ubuntu `apt-get install libompl-dev cmake g++`.
cmake_minimum_required(VERSION 3.16)
project(derrt_ompl_native CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(ompl REQUIRED)
add_executable(ompl_native runner.cpp)
target_include_directories(ompl_native PRIVATE ${OMPL_INCLUDE_DIRS})
# OMPL's own library is enough: it brings its Boost libraries with it (Debian's libompl-dev
# lists Boost's development files in OMPL_LIBRARIES without depending on all of them)
find_library(OMPL_LIBRARY ompl HINTS ${OMPL_LIBRARY_DIRS} REQUIRED)
target_link_libraries(ompl_native PRIVATE ${OMPL_LIBRARY})

# The SE(2) footprint runner of benchmarks/ompl_footprint.py (kept out of `all`, so building ompl_native is
# as before): derrt's footprint check, at -O2 (the last -O wins over the Release flags) and without fused
# multiply-adds, so that it computes derrt's numbers.
add_executable(ompl_footprint EXCLUDE_FROM_ALL footprint_runner.cpp)   # built by name: --target ompl_footprint
target_include_directories(ompl_footprint PRIVATE ${OMPL_INCLUDE_DIRS})
target_compile_options(ompl_footprint PRIVATE -O2 -ffp-contract=off)
target_link_libraries(ompl_footprint PRIVATE ${OMPL_LIBRARY})
