# Run by `cmake --install` (python/CMakeLists.txt sets TREEMESH_PYTHON,
# TREEMESH_PYTHON_INSTALL_DIR, TREEMESH_INSTALL_DATADIR, TREEMESH_PY_FILES): installs the
# package `treemesh` into site-packages under this install's prefix (the interpreter's own
# site folder there, else the posix_prefix scheme's), with a _paths.py that
# says where PREFIX/share/treemesh (the bundled model) is from the package folder.
set(prefix "$ENV{DESTDIR}${CMAKE_INSTALL_PREFIX}")
set(rel "${TREEMESH_PYTHON_INSTALL_DIR}")
if(NOT rel)
  execute_process(COMMAND "${TREEMESH_PYTHON}" -c [=[
import os, site, sys, sysconfig
prefix = os.path.realpath(sys.argv[1])
# The interpreter's site folders under the prefix; the closest one to it (/usr holds
# lib/python3/dist-packages and, deeper, /usr/local's folder).
candidates = [site.getusersitepackages()] + list(site.getsitepackages())
under = [os.path.relpath(os.path.realpath(d), prefix) for d in candidates
         if os.path.realpath(d).startswith(prefix + os.sep)]
if under:
    print(min(under, key=lambda r: (r.count(os.sep), under.index(r))))
else:
    scheme = sysconfig.get_path("platlib", "posix_prefix", vars={"base": prefix, "platbase": prefix})
    print(os.path.relpath(scheme, prefix))
]=] "${CMAKE_INSTALL_PREFIX}" OUTPUT_VARIABLE rel OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0 OR NOT rel)
    message(FATAL_ERROR "treemesh: cannot find site-packages under ${CMAKE_INSTALL_PREFIX} with ${TREEMESH_PYTHON}")
  endif()
endif()
set(dest "${prefix}/${rel}/treemesh")
file(INSTALL ${TREEMESH_PY_FILES} DESTINATION "${dest}")
file(RELATIVE_PATH share_rel "/p/${rel}/treemesh" "/p/${TREEMESH_INSTALL_DATADIR}/treemesh")
file(WRITE "${dest}/_paths.py" "# Written by cmake --install (python/install_package.cmake).\nINSTALLED_SHARE_RELATIVE = '${share_rel}'\n")
message(STATUS "Installing: the Python package treemesh into ${dest}")
