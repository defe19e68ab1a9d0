# Dependencies, found once here. Required: fmt, nlohmann-json, CLI11, nanoflann (the last
# three header-only), zlib, threads. Optional, each one missing leaves out what needs it:
#   assimp         mesh formats without a reader of treemesh's own (OBJ, STL, OFF, glTF, FBX, ...)
#   meshoptimizer  decimation (baseline decimate, generate --decimate)
#   Qhull          the convex-hull baseline
#   PNG            render, gallery thumbnails
#   LibArchive     dataset fetch
#   CURL           model fetch: the published weights, any https URL, the hub (libcurl4-openssl-dev)
#   Open3D         Poisson / ball-pivoting baselines (src/CMakeLists.txt)
# A machine without the required packages (a GPU box with only a pip PyTorch) can point
# TREEMESH_VENDOR_DIR at a folder holding their headers (include/), libz.a (lib/) and a
# googletest source tree (googletest/): scripts/device-vendor.sh makes one from Debian's files.
set(TREEMESH_VENDOR_DIR "" CACHE PATH "folder with carried headers, libz.a and googletest sources")
if(TREEMESH_VENDOR_DIR AND NOT IS_DIRECTORY "${TREEMESH_VENDOR_DIR}")
  message(FATAL_ERROR "TREEMESH_VENDOR_DIR=${TREEMESH_VENDOR_DIR} is not a folder")
endif()

# find_package(NAME), else an INTERFACE target TARGET on the vendored headers when HEADER is
# there, else a configure error naming the Debian package.
function(treemesh_require name target header debian)
  find_package(${name} QUIET)
  if(TARGET ${target})
    return()
  endif()
  if(TREEMESH_VENDOR_DIR AND EXISTS "${TREEMESH_VENDOR_DIR}/include/${header}")
    add_library(${target} INTERFACE IMPORTED GLOBAL)
    target_include_directories(${target} INTERFACE "${TREEMESH_VENDOR_DIR}/include")
    if(name STREQUAL "fmt")
      target_compile_definitions(${target} INTERFACE FMT_HEADER_ONLY=1)
    endif()
    message(STATUS "treemesh: ${name} from ${TREEMESH_VENDOR_DIR}/include")
    return()
  endif()
  message(FATAL_ERROR "treemesh needs ${name} (Debian: ${debian}; or TREEMESH_VENDOR_DIR)")
endfunction()

treemesh_require(fmt fmt::fmt fmt/format.h libfmt-dev)
treemesh_require(nlohmann_json nlohmann_json::nlohmann_json nlohmann/json.hpp nlohmann-json3-dev)
treemesh_require(CLI11 CLI11::CLI11 CLI/CLI.hpp libcli11-dev)
treemesh_require(nanoflann nanoflann::nanoflann nanoflann.hpp libnanoflann-dev)
find_package(Threads REQUIRED)
if(TREEMESH_VENDOR_DIR AND EXISTS "${TREEMESH_VENDOR_DIR}/lib/libz.a")
  find_package(ZLIB QUIET)
  if(NOT ZLIB_FOUND)
    set(ZLIB_ROOT "${TREEMESH_VENDOR_DIR}")
  endif()
endif()
find_package(ZLIB REQUIRED)

set(TREEMESH_LEFT_OUT "")
macro(treemesh_optional name what)
  find_package(${name} QUIET)
  if(${name}_FOUND)
    set(TREEMESH_HAVE_${name} ON)
  else()
    set(TREEMESH_HAVE_${name} OFF)
    list(APPEND TREEMESH_LEFT_OUT "${what} (${name})")
  endif()
endmacro()
treemesh_optional(assimp "mesh formats read through assimp: OBJ, STL, OFF, glTF, FBX, DAE")
treemesh_optional(meshoptimizer "decimation")
treemesh_optional(Qhull "the convex-hull baseline")
treemesh_optional(PNG "render and gallery thumbnails")
treemesh_optional(LibArchive "dataset fetch")
treemesh_optional(CURL "model fetch over HTTP(S): download the weights by hand instead")
