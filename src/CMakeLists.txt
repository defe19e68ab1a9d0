# treemesh_core: mesh pipeline, tokenizer, data, evaluation, checkpoints, the model's
# description. No LibTorch: every folder of src/ but nn/ and train/ (LibTorch) and kernels/
# (its own library, below).
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/mesh/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/mesh/formats/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/util/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/token/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/data/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/eval/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/ckpt/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/model/*.cpp)
# Open3D is not part of the core: see treemesh_open3d below.
set(OPEN3D_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/eval/reconstruct_open3d.cpp)
list(REMOVE_ITEM CORE_SOURCES ${OPEN3D_SOURCES})
add_library(treemesh_core STATIC ${CORE_SOURCES})
target_include_directories(treemesh_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(treemesh_core
  PUBLIC fmt::fmt nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE nanoflann::nanoflann ZLIB::ZLIB)
# Optional libraries (cmake/dependencies.cmake): each found one is linked and its one user
# file compiled with TREEMESH_HAVE_<NAME>; without it that file says what is left out.
# (They are found in the top directory, so every directory that links treemesh_core sees them.)
function(treemesh_core_optional name source)
  if(TREEMESH_HAVE_${name})
    foreach(t ${ARGN})
      target_link_libraries(treemesh_core PRIVATE ${t})
    endforeach()
    string(TOUPPER ${name} upper)
    set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/${source} APPEND PROPERTY
      COMPILE_DEFINITIONS TREEMESH_HAVE_${upper}=1)
  endif()
endfunction()
treemesh_core_optional(assimp mesh/read_mesh.cpp assimp::assimp)
treemesh_core_optional(meshoptimizer mesh/decimate.cpp meshoptimizer::meshoptimizer)
treemesh_core_optional(Qhull eval/convex_hull.cpp Qhull::qhull_r)
treemesh_core_optional(PNG eval/png_codec.cpp PNG::PNG)
treemesh_core_optional(LibArchive data/archive.cpp LibArchive::LibArchive)
treemesh_core_optional(CURL util/http_fetch.cpp CURL::libcurl)
# The source tree, for the default model and viewer bundle of a binary run from its build
# folder (an installed one finds PREFIX/share/treemesh relative to itself: install_paths.hpp),
# from the generated treemesh_build_paths.h (see the top CMakeLists.txt).
set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/util/install_paths.cpp APPEND PROPERTY
  INCLUDE_DIRECTORIES ${PROJECT_BINARY_DIR}/generated)
# Open3D lives in the object library treemesh_open3d, whose one file registers itself as the
# reconstruction backend: linked into treemesh-full and the tests, not into the light CLI.
find_package(Open3D QUIET)
if(Open3D_FOUND)
  foreach(t Open3D::Open3D Open3D::3rdparty_eigen3 Open3D::3rdparty_fmt Eigen3::Eigen)
    if(TARGET ${t})
      set_target_properties(${t} PROPERTIES IMPORTED_GLOBAL TRUE)
    endif()
  endforeach()
  add_library(treemesh_open3d OBJECT ${OPEN3D_SOURCES})
  target_link_libraries(treemesh_open3d PUBLIC treemesh_core Open3D::Open3D)
endif()

# treemesh_kernels: the CPU decode kernels (GEMV, int8 GEMV, attention, softmax), torch-free,
# one body per ISA picked at run time (kernels/isa.cpp). Only the kernels_<isa>.cpp files get
# their ISA's flags, so no other code can execute those instructions on a CPU without them.
set(KERNELS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
set(KERNEL_SOURCES ${KERNELS_DIR}/gemv.cpp ${KERNELS_DIR}/isa.cpp ${KERNELS_DIR}/kernels_scalar.cpp)
function(treemesh_kernel_file file)
  list(JOIN ARGN ";" flags)
  set_source_files_properties(${KERNELS_DIR}/${file} PROPERTIES COMPILE_OPTIONS "${flags}")
  set(KERNEL_SOURCES ${KERNEL_SOURCES} ${KERNELS_DIR}/${file} PARENT_SCOPE)
endfunction()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64|i.86)$")
  treemesh_kernel_file(kernels_avx2.cpp -mavx2 -mfma -mf16c)
  set(avx512 -mavx512f -mavx512bw -mavx512vl -mavx2 -mfma -mf16c)
  treemesh_kernel_file(kernels_avx512.cpp ${avx512})
  treemesh_kernel_file(kernels_avx512_bf16.cpp ${avx512} -mavx512bf16)
  treemesh_kernel_file(kernels_avx512_vnni.cpp ${avx512} -mavx512vnni)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  treemesh_kernel_file(kernels_neon.cpp)
  treemesh_kernel_file(kernels_neon_dotprod.cpp -march=armv8.2-a+dotprod)
endif()
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_library(treemesh_kernels STATIC ${KERNEL_SOURCES})
target_include_directories(treemesh_kernels PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
# The splitter's OpenMP region runs in the caller's libgomp (the one LibTorch uses).
target_link_libraries(treemesh_kernels PUBLIC OpenMP::OpenMP_CXX)

# treemesh_torch: the modules, KV cache, generation, weights loading (nn/) and training
# (train/), on LibTorch.
if(TREEMESH_WITH_TORCH)
  # GLOBAL: apps/ and tests/ link treemesh_torch, whose usage names the imported torch targets
  find_package(Torch REQUIRED GLOBAL)
  file(GLOB TORCH_SOURCES CONFIGURE_DEPENDS
    ${CMAKE_CURRENT_SOURCE_DIR}/nn/*.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/train/*.cpp)
  if(TORCH_SOURCES)
    add_library(treemesh_torch STATIC ${TORCH_SOURCES})
    target_link_libraries(treemesh_torch PUBLIC treemesh_core ${TORCH_LIBRARIES})
    # The pip wheels' libtorch.so exports its own copy of std::filesystem (64 symbols), which
    # would be found before libstdc++'s: std::filesystem::remove_all then jumped to address
    # 0. libstdc++ named first on every consumer's link line comes first in the search.
    target_link_options(treemesh_torch INTERFACE "LINKER:--push-state,--no-as-needed" "-lstdc++" "LINKER:--pop-state")
    # The pip wheels ship their own fmt headers (fmt 12 in torch/include/fmt), found before
    # Debian's (fmt 9, whose compiled library we link) in every file that sees LibTorch's
    # include folder. Those files use that fmt header-only: its inline namespace (fmt::v12)
    # keeps it apart from the core library's fmt::v9.
    foreach(dir ${TORCH_INCLUDE_DIRS})
      if(EXISTS "${dir}/fmt/format-inl.h")
        target_compile_definitions(treemesh_torch PUBLIC FMT_HEADER_ONLY=1)
        message(STATUS "treemesh: LibTorch ships fmt (${dir}/fmt): header-only in the files that include it")
        break()
      endif()
    endforeach()
    target_compile_options(treemesh_torch PRIVATE -Wno-unused-parameter -Wno-sign-compare)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/nn/torch_pch.hpp)
      target_precompile_headers(treemesh_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/nn/torch_pch.hpp)
    endif()
    # The decode kernels (treemesh_kernels) split rows with OpenMP directly.
    target_link_libraries(treemesh_torch PUBLIC treemesh_kernels)
    # NCCL process groups (src/train/distributed_nccl.cpp): asked for with TREEMESH_WITH_NCCL
    # against a CUDA LibTorch built with c10d NCCL; nccl.h comes from NCCL_INCLUDE_DIR or a
    # pip nvidia-nccl package. Without it, multi-GPU runs use Gloo through host copies.
    if(TREEMESH_WITH_NCCL)
      set(torch_defs "")
      if(TARGET torch_cuda)
        get_target_property(torch_defs torch_cuda INTERFACE_COMPILE_DEFINITIONS)
      endif()
      if(NOT NCCL_INCLUDE_DIR)
        execute_process(COMMAND python3 -c "import nvidia.nccl, os; print(os.path.dirname(nvidia.nccl.__file__) + '/include')"
          OUTPUT_VARIABLE NCCL_INCLUDE_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      endif()
      if(NOT "${torch_defs}" MATCHES "USE_C10D_NCCL")
        message(FATAL_ERROR "TREEMESH_WITH_NCCL: this LibTorch has no c10d NCCL (a CPU build?)")
      endif()
      if(NOT EXISTS "${NCCL_INCLUDE_DIR}/nccl.h")
        message(FATAL_ERROR "TREEMESH_WITH_NCCL: nccl.h not found (set NCCL_INCLUDE_DIR)")
      endif()
      set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/train/distributed_nccl.cpp APPEND PROPERTY
        COMPILE_DEFINITIONS TREEMESH_WITH_NCCL=1)
      target_include_directories(treemesh_torch PRIVATE ${NCCL_INCLUDE_DIR})
      message(STATUS "treemesh: NCCL process groups (nccl.h from ${NCCL_INCLUDE_DIR})")
    endif()
  endif()
endif()
