cmake_minimum_required(VERSION 3.22)
project(treemesh VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(TREEMESH_WITH_TORCH "Build the LibTorch model, generation and training" ON)
option(TREEMESH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TREEMESH_BUILD_BENCH "Build the Google Benchmark programs" ON)

find_package(assimp REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(nanoflann REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)

# tcmalloc: glibc malloc makes LibTorch steps several times slower (page faults).
find_library(TCMALLOC_LIB NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

add_subdirectory(src)
add_subdirectory(apps)

if(TREEMESH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(TREEMESH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
