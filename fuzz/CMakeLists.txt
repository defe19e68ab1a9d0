# Fuzz targets: each fuzz/*_fuzz.cpp defines LLVMFuzzerTestOneInput over untrusted bytes.
#  - Always: NAME_replay, the target with replay_main.cpp (any compiler), run by ctest on
#    its seed files plus deterministic prefixes and corruptions of them (label "fuzz").
#  - With TREEMESH_BUILD_FUZZ under clang: NAME, the libFuzzer program (scripts/fuzz.sh);
#    the whole build is then instrumented for coverage (top-level CMakeLists.txt).
set(FUZZ_SEEDS_ckpt_open_fuzz ${PROJECT_SOURCE_DIR}/tests/fixtures/ckpt)
set(FUZZ_SEEDS_tmw_open_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/tmw)
set(FUZZ_SEEDS_safetensors_open_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/safetensors)
set(FUZZ_SEEDS_tmsq_parse_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/tmsq)
set(FUZZ_SEEDS_mesh_formats_fuzz ${PROJECT_SOURCE_DIR}/tests/fixtures/dataset/real/0ad_kart_s_wall_s.pmd
    ${PROJECT_SOURCE_DIR}/tests/fixtures/dataset/real/megaglest_stone3.g3d
    ${PROJECT_SOURCE_DIR}/tests/fixtures/dataset/real/stk_tire.spm ${CMAKE_CURRENT_SOURCE_DIR}/corpus/points)

set(FUZZ_SEEDS_scene_guard_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/scene)
set(FUZZ_SEEDS_config_json_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/json)
set(FUZZ_SEEDS_pickle_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/pickle)
set(FUZZ_SEEDS_shard_record_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/shard)
set(FUZZ_SEEDS_manifest_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/manifest)

file(GLOB FUZZ_TARGETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${FUZZ_TARGETS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name}_replay ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
  target_link_libraries(${name}_replay PRIVATE treemesh_core)
  if(TREEMESH_BUILD_TESTS)
    add_test(NAME fuzz_replay.${name} COMMAND ${name}_replay --mutations 400 ${FUZZ_SEEDS_${name}})
    set_tests_properties(fuzz_replay.${name} PROPERTIES LABELS "core;fuzz")
  endif()
  if(TREEMESH_FUZZ_WITH_LIBFUZZER)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE treemesh_core)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
# manifest_fuzz opens its manifests beside this shard.
foreach(t manifest_fuzz_replay manifest_fuzz)
  if(TARGET ${t})
    target_compile_definitions(${t} PRIVATE
      TREEMESH_FUZZ_SHARD="${CMAKE_CURRENT_SOURCE_DIR}/corpus/manifest_shard/shard-00000.tmds")
  endif()
endforeach()

# A GCC build with TREEMESH_BUILD_FUZZ: the libFuzzer programs come from a clang build of
# this tree (core library and fuzz/ only) in BUILD/fuzz-clang, made as part of this build.
if(TREEMESH_BUILD_FUZZ AND NOT TREEMESH_FUZZ_WITH_LIBFUZZER)
  find_program(CLANGXX NAMES clang++ clang++-14)
  if(CLANGXX)
    include(ExternalProject)
    ExternalProject_Add(fuzz_clang
      SOURCE_DIR ${PROJECT_SOURCE_DIR}
      BINARY_DIR ${CMAKE_BINARY_DIR}/fuzz-clang
      CMAKE_ARGS -G Ninja -DCMAKE_CXX_COMPILER=${CLANGXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
                 -DTREEMESH_BUILD_FUZZ=ON -DTREEMESH_WITH_TORCH=OFF -DTREEMESH_BUILD_TESTS=OFF
                 -DTREEMESH_BUILD_BENCH=OFF
      BUILD_COMMAND ${CMAKE_COMMAND} --build <BINARY_DIR> --target fuzz_programs
      INSTALL_COMMAND ""
      BUILD_ALWAYS ON)
  else()
    message(WARNING "TREEMESH_BUILD_FUZZ: no clang++ found (apt-get install clang); only the replay programs are built")
  endif()
endif()
if(TREEMESH_FUZZ_WITH_LIBFUZZER)
  add_custom_target(fuzz_programs)
  foreach(src ${FUZZ_TARGETS})
    get_filename_component(name ${src} NAME_WE)
    add_dependencies(fuzz_programs ${name})
  endforeach()
endif()
