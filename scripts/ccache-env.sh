# Sourced by every build script (build.sh, build-torch2.sh, test-sanitize.sh): ccache settings
# under which a fresh clone in another folder (CI's) hits the objects a session compiled.
#   base_dir + no hash_dir: absolute paths in compile lines become relative to the build folder
#   sloppiness: the precompiled header of treemesh_torch is cached (pch_defines, time_macros);
#               a fresh clone's new file times do not matter (include_file_mtime/ctime)
#   max size: the three builds (build, build-torch2, build-asan) hold about 6 GB of objects
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$(pwd -P)}
export CCACHE_NOHASHDIR=${CCACHE_NOHASHDIR:-1}
export CCACHE_SLOPPINESS=${CCACHE_SLOPPINESS:-pch_defines,time_macros,include_file_mtime,include_file_ctime}
export CCACHE_MAXSIZE=${CCACHE_MAXSIZE:-20G}
