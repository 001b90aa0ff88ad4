cmake_minimum_required(VERSION 3.18)
project(ProstaSim VERSION 0.1.0 LANGUAGES C CXX)

# Why: users build once and run; Release is the only sensible default for a solver.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra)
include(ProstasimSanitizers)

# Where tests and stages find bundled data and the shared reference folder.
set(PROSTASIM_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)
set(PROSTASIM_SHARED_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../shared CACHE PATH
    "Shared reference folder (real label maps); tests that need it skip when absent")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(NiftiLib REQUIRED)
find_package(Teem REQUIRED)
find_package(Gmsh REQUIRED)
find_package(Cholmod REQUIRED)
find_package(CGAL REQUIRED)
find_package(GTest REQUIRED)

enable_testing()

add_subdirectory(pipeline)
add_subdirectory(segmentation)
add_subdirectory(meshing)
add_subdirectory(solver)
add_subdirectory(stages)
add_subdirectory(tests)
add_subdirectory(benchmarks)
