# treemesh_core: mesh pipeline, tokenizer, data and evaluation. No LibTorch.
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/mesh/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/mesh/formats/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/util/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/token/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/data/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/eval/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/ckpt/*.cpp)
# The model's sizes and state-dict layout need no LibTorch: they live in the core library so
# that checkpoint tools, inspect-model and config checks stay light.
set(MODEL_CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/model/model_config.cpp)
list(APPEND CORE_SOURCES ${MODEL_CORE_SOURCES})
add_library(treemesh_core STATIC ${CORE_SOURCES})
target_include_directories(treemesh_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(treemesh_core
  PUBLIC fmt::fmt nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE assimp::assimp meshoptimizer::meshoptimizer nanoflann::nanoflann ZLIB::ZLIB)
target_compile_definitions(treemesh_core PUBLIC TREEMESH_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
# eval: convex hull baseline (qhull), PNG renders (libpng), surface reconstruction baselines
# (Open3D, optional: without it those two baselines report that they are not built in).
find_package(Qhull REQUIRED)
find_package(PNG REQUIRED)
find_package(Open3D QUIET)
# treemesh_core is static: its private link targets must be visible where it is linked.
set_target_properties(Qhull::qhull_r PNG::PNG PROPERTIES IMPORTED_GLOBAL TRUE)
target_link_libraries(treemesh_core PRIVATE Qhull::qhull_r PNG::PNG)
if(Open3D_FOUND)
  foreach(t Open3D::Open3D Open3D::3rdparty_eigen3 Open3D::3rdparty_fmt Eigen3::Eigen)
    if(TARGET ${t})
      set_target_properties(${t} PROPERTIES IMPORTED_GLOBAL TRUE)
    endif()
  endforeach()
  target_link_libraries(treemesh_core PRIVATE Open3D::Open3D)
  target_compile_definitions(treemesh_core PRIVATE TREEMESH_HAVE_OPEN3D=1)
endif()
target_compile_definitions(treemesh_core PRIVATE TREEMESH_WEB_DIR="${PROJECT_SOURCE_DIR}/web")

# treemesh_torch: model, checkpoints, generation, training (LibTorch).
if(TREEMESH_WITH_TORCH)
  # GLOBAL: apps/ and tests/ link treemesh_torch, whose usage names the imported torch targets
  find_package(Torch REQUIRED GLOBAL)
  file(GLOB TORCH_SOURCES CONFIGURE_DEPENDS
    ${CMAKE_CURRENT_SOURCE_DIR}/model/*.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/train/*.cpp)
  list(REMOVE_ITEM TORCH_SOURCES ${MODEL_CORE_SOURCES})
  if(TORCH_SOURCES)
    add_library(treemesh_torch STATIC ${TORCH_SOURCES})
    target_link_libraries(treemesh_torch PUBLIC treemesh_core ${TORCH_LIBRARIES})
    target_compile_options(treemesh_torch PRIVATE -Wno-unused-parameter -Wno-sign-compare)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/model/torch_pch.hpp)
      target_precompile_headers(treemesh_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/model/torch_pch.hpp)
    endif()
    # The decode kernels split rows with OpenMP directly (the same libgomp LibTorch uses);
    # gemv.cpp has no torch headers, so it skips the precompiled header and its flags.
    find_package(OpenMP REQUIRED COMPONENTS CXX)
    set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/model/gemv.cpp PROPERTIES
      SKIP_PRECOMPILE_HEADERS ON COMPILE_OPTIONS "${OpenMP_CXX_FLAGS}")
    target_link_libraries(treemesh_torch PUBLIC OpenMP::OpenMP_CXX)
  endif()
endif()
