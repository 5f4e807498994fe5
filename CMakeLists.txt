cmake_minimum_required(VERSION 3.25)
# C is enabled because FindHDF5 needs it.
project(grainmesh VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRAINMESH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRAINMESH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GRAINMESH_BUILD_BENCHMARKS "Build Google Benchmark micro-benchmarks" OFF)

# Debian 12 installs OpenVDB's find module here, not on the default module path.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)

find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenVDB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(TIFF REQUIRED)
find_package(PNG REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(draco REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LMDB REQUIRED IMPORTED_TARGET lmdb)

add_compile_options(-Wall -Wextra)
if(GRAINMESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(src)

# Optional peer tool for the benchmark suite (scripts/bench/bench.py; Debian: libmeshoptimizer-dev).
find_package(meshoptimizer CONFIG QUIET)
if(meshoptimizer_FOUND)
  add_subdirectory(scripts/peers)
endif()

if(GRAINMESH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
