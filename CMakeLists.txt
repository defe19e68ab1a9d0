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
option(TREEMESH_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TREEMESH_WITH_NCCL "NCCL process groups for multi-GPU training (a CUDA LibTorch with c10d NCCL)" OFF)
option(TREEMESH_BUILD_FUZZ "Also build the libFuzzer programs of fuzz/ (needs clang)" OFF)
# The Python module (python/, `import treemesh`): on when pybind11 and a Python with numpy
# are found (Debian: pybind11-dev python3-pybind11 python3-numpy python3-dev).
set(TREEMESH_BUILD_PYTHON AUTO CACHE STRING "Build the Python module: AUTO (when pybind11 is found), ON or OFF")

include(cmake/dependencies.cmake)
include(cmake/python.cmake)

# tcmalloc: glibc malloc makes LibTorch steps several times slower (page faults). Not in a
# sanitizer build: ASan brings its own allocator, and tcmalloc's start-up registration is
# reported as a leak in every process.
if(TREEMESH_SANITIZE)
  unset(TCMALLOC_LIB CACHE)
  set(TCMALLOC_LIB "")
else()
  find_library(TCMALLOC_LIB NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# The test scripts (scripts/test.sh, scripts/test-torch2.sh) turn this on: a warning in either
# LibTorch configuration fails CI the same way. Off for users' builds (another compiler may warn).
option(TREEMESH_WERROR "Treat compile warnings as errors" OFF)
if(TREEMESH_WERROR)
  add_compile_options(-Werror)
endif()

# Sanitizers (scripts/test-sanitize.sh): any report ends the process, so a test that
# over-reads or overflows fails instead of printing a warning.
if(TREEMESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer programs: in a clang build the whole tree gets coverage instrumentation here; in
# a GCC build fuzz/ configures a clang build of its own beside this one (if clang is found).
set(TREEMESH_FUZZ_WITH_LIBFUZZER OFF)
if(TREEMESH_BUILD_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(TREEMESH_FUZZ_WITH_LIBFUZZER ON)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=fuzzer-no-link,address,undefined)
endif()

add_subdirectory(src)
add_subdirectory(apps)
include(cmake/install.cmake)

# Tests: Debian's GoogleTest, else a googletest source tree (TREEMESH_VENDOR_DIR/googletest
# or /usr/src/googletest) built here; without either the tests are left out.
if(TREEMESH_BUILD_TESTS)
  find_package(GTest QUIET)
  if(NOT TARGET GTest::gtest_main)
    foreach(dir "${TREEMESH_VENDOR_DIR}/googletest" /usr/src/googletest)
      if(EXISTS "${dir}/CMakeLists.txt" AND NOT TARGET GTest::gtest_main)
        set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
        add_subdirectory("${dir}" "${PROJECT_BINARY_DIR}/googletest" EXCLUDE_FROM_ALL)
        if(NOT TARGET GTest::gtest_main)  # googletest >= 1.11 makes these itself
          add_library(GTest::gtest ALIAS gtest)
          add_library(GTest::gtest_main ALIAS gtest_main)
        endif()
        message(STATUS "treemesh: GoogleTest built from ${dir}")
      endif()
    endforeach()
  endif()
  if(TARGET GTest::gtest_main)
    enable_testing()
    add_subdirectory(tests)
  else()
    list(APPEND TREEMESH_LEFT_OUT "the tests (GoogleTest: libgtest-dev)")
  endif()
endif()
add_subdirectory(fuzz)
if(TREEMESH_PYTHON_ENABLED)
  add_subdirectory(python)
endif()
if(TREEMESH_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    list(APPEND TREEMESH_LEFT_OUT "the Google Benchmark programs (libbenchmark-dev)")
  endif()
endif()

if(TREEMESH_LEFT_OUT)
  list(JOIN TREEMESH_LEFT_OUT "\n  " left_out)
  message(STATUS "treemesh: this build leaves out:\n  ${left_out}")
else()
  message(STATUS "treemesh: every optional part is built")
endif()
