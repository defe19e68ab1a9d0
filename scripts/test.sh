#!/usr/bin/env bash
# The whole test suite: installs dependencies (Debian packages), builds, runs ctest.
# Then the core tests (the fuzz replays and hostile-input tests among them) again under
# AddressSanitizer + UndefinedBehaviorSanitizer (scripts/test-sanitize.sh, a second build in
# build-asan/); TREEMESH_SANITIZE_TESTS=0 skips that part.
# Usage (as root on Debian 12): scripts/test.sh [ctest args, e.g. -L core]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
# The PyPI packages of the interop tests (ctest python.interop), in a cached venv; one that
# cannot be installed makes its tests skip, naming it, rather than failing the run here.
scripts/install-python-interop.sh > /dev/null || echo "test.sh: scripts/install-python-interop.sh failed; the interop tests will skip" >&2
# ON: a quickstart build may have turned them off; warnings fail the build here (not for users)
scripts/build.sh -DTREEMESH_BUILD_TESTS=ON -DTREEMESH_BUILD_BENCH=ON -DTREEMESH_WERROR=ON
ctest --test-dir build --output-on-failure --timeout 600 -j 2 "$@"
if [ "${TREEMESH_SANITIZE_TESTS:-1}" = 1 ]; then
  scripts/test-sanitize.sh
fi
