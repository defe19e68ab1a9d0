# cmake --install build --prefix P: the two executables, the bundled model, the viewer bundle,
# the docs, the core library with its headers, a CMake package (find_package(treemesh)) and a
# pkg-config file. Everything is found relative to the executable at run time
# (include/treemesh/util/install_paths.hpp), so a moved prefix keeps working.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# What the installed core library needs, from what this build found.
set(TREEMESH_CONFIG_DEPENDENCIES "")
set(TREEMESH_PC_REQUIRES_PRIVATE "zlib")
set(TREEMESH_PC_LIBS_PRIVATE "-lpthread")
foreach(dep assimp meshoptimizer Qhull PNG LibArchive CURL)
  if(TREEMESH_HAVE_${dep})
    list(APPEND TREEMESH_CONFIG_DEPENDENCIES ${dep})
  endif()
endforeach()
# pkg-config names (meshoptimizer has no .pc file: its library goes to Libs.private)
foreach(pair "assimp;assimp" "Qhull;qhull_r" "PNG;libpng" "LibArchive;libarchive" "CURL;libcurl")
  list(GET pair 0 dep)
  list(GET pair 1 pc)
  if(TREEMESH_HAVE_${dep})
    string(APPEND TREEMESH_PC_REQUIRES_PRIVATE " ${pc}")
  endif()
endforeach()
if(TREEMESH_HAVE_meshoptimizer)
  string(PREPEND TREEMESH_PC_LIBS_PRIVATE "-lmeshoptimizer ")
endif()

install(TARGETS treemesh RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET treemesh-full)
  install(TARGETS treemesh-full RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/default DESTINATION ${CMAKE_INSTALL_DATADIR}/treemesh/models)
install(FILES ${PROJECT_SOURCE_DIR}/web/dist/treemesh-viewer.js DESTINATION ${CMAKE_INSTALL_DATADIR}/treemesh/web OPTIONAL)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs)

install(TARGETS treemesh_core EXPORT treemeshTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/treemesh DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT treemeshTargets NAMESPACE treemesh:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/treemesh)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/treemeshConfig.cmake.in
  ${PROJECT_BINARY_DIR}/treemeshConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/treemesh
  PATH_VARS CMAKE_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/treemeshConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/treemeshConfig.cmake ${PROJECT_BINARY_DIR}/treemeshConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/treemesh)
configure_file(${PROJECT_SOURCE_DIR}/cmake/treemesh.pc.in ${PROJECT_BINARY_DIR}/treemesh.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/treemesh.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
