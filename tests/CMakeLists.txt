include(GoogleTest)
# Core tests: every tests/core/*_test.cpp, one binary, each TEST its own ctest entry.
file(GLOB CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp)
# The decode kernels' test is its own small program on treemesh_kernels alone (label core):
# built without the core library, as scripts/test-arm.sh cross-builds it.
list(REMOVE_ITEM CORE_TESTS ${CMAKE_CURRENT_SOURCE_DIR}/core/kernels_test.cpp)
add_executable(treemesh_kernels_tests ${CMAKE_CURRENT_SOURCE_DIR}/core/kernels_test.cpp)
target_link_libraries(treemesh_kernels_tests PRIVATE treemesh_kernels GTest::gtest_main)
gtest_discover_tests(treemesh_kernels_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)
add_executable(treemesh_core_tests ${CORE_TESTS})
target_link_libraries(treemesh_core_tests PRIVATE treemesh_core GTest::gtest_main ZLIB::ZLIB)
if(TARGET treemesh_open3d)  # the Poisson / ball-pivoting baselines' tests
  target_link_libraries(treemesh_core_tests PRIVATE treemesh_open3d)
endif()
target_include_directories(treemesh_core_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
if(LibArchive_FOUND)  # data_archive_test writes its packages with libarchive
  target_link_libraries(treemesh_core_tests PRIVATE LibArchive::LibArchive)
  target_compile_definitions(treemesh_core_tests PRIVATE TREEMESH_HAVE_LIBARCHIVE=1)
endif()
add_dependencies(treemesh_core_tests treemesh)
gtest_discover_tests(treemesh_core_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)

# A LibTorch test program: every tests/DIR/*.cpp plus core/test_util.cpp (the shared helpers:
# running the CLI, temporary folders), each TEST its own ctest entry under LABEL.
function(treemesh_torch_test_program name dir label)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources} ${CMAKE_CURRENT_SOURCE_DIR}/core/test_util.cpp)
  target_link_libraries(${name} PRIVATE treemesh_torch GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
  add_dependencies(${name} treemesh)
  if(TCMALLOC_LIB)
    target_link_options(${name} PRIVATE -Wl,--no-as-needed)
    target_link_libraries(${name} PRIVATE ${TCMALLOC_LIB})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS ${label} ${ARGN})
endfunction()

if(TREEMESH_WITH_TORCH AND TARGET treemesh_torch)
  treemesh_torch_test_program(treemesh_torch_tests torch torch)
  # GPU checks (label cuda): built in every torch build, each test skips where no GPU is.
  treemesh_torch_test_program(treemesh_cuda_tests cuda cuda)
  # Minutes-long checks (label slow): the learning test trains a model from scratch. Their
  # own time limit, since they share the 2 cores with the rest of the suite under ctest -j.
  treemesh_torch_test_program(treemesh_slow_tests slow slow TIMEOUT 2400)
endif()

# The library layers (scripts/check-layers.py): no include runs to the same or a higher
# layer, and the core's folders include no LibTorch header.
find_program(TREEMESH_LAYERS_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT TREEMESH_LAYERS_PYTHON)
  find_program(TREEMESH_LAYERS_PYTHON NAMES python3)
endif()
if(TREEMESH_LAYERS_PYTHON)
  add_test(NAME layout.layers COMMAND ${TREEMESH_LAYERS_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/check-layers.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(layout.layers PROPERTIES LABELS core)
endif()
