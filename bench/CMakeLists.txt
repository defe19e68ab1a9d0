file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
# The decode kernels' bandwidth per ISA: a plain program on treemesh_kernels alone.
list(REMOVE_ITEM BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/kernels_bench.cpp)
add_executable(kernels_bench ${CMAKE_CURRENT_SOURCE_DIR}/kernels_bench.cpp)
target_link_libraries(kernels_bench PRIVATE treemesh_kernels)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE treemesh_core benchmark::benchmark)
  if(TCMALLOC_LIB)  # as the CLI: glibc malloc page-faults on every large buffer
    target_link_options(${name} PRIVATE -Wl,--no-as-needed)
    target_link_libraries(${name} PRIVATE ${TCMALLOC_LIB})
  endif()
endforeach()
# Generated test shapes (tori of a given face count) live with the tests.
if(TARGET tokenizer_bench)
  target_sources(tokenizer_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/core/primitives.cpp)
  target_include_directories(tokenizer_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/core ${PROJECT_BINARY_DIR}/generated)
endif()
