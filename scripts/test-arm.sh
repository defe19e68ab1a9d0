#!/usr/bin/env bash
# The decode kernels on AArch64: cross-builds treemesh_kernels (src/kernels, the NEON and
# NEON-dotprod bodies) and tests/core/kernels_test.cpp with g++-aarch64-linux-gnu against a
# GoogleTest built from /usr/src/googletest, into ./build-arm, and runs the test under
# qemu-aarch64 twice: as a CPU with dotprod (qemu's "max") and as a Cortex-A53 without it,
# so both int8 bodies run. The whole project is not cross-built (its other dependencies have
# no aarch64 packages here), so this compiles the few files directly.
# Usage: scripts/test-arm.sh [gtest args, e.g. --gtest_filter='*Int8*']
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ccache-env.sh
scripts/install-deps.sh g++-aarch64-linux-gnu qemu-user libgtest-dev
CXX=aarch64-linux-gnu-g++
launch=()  # ccache where present: CI's fresh clone reuses the objects of an earlier run
command -v ccache >/dev/null && launch=(ccache)
OUT=build-arm
GTEST=/usr/src/googletest/googletest
FLAGS=(-std=gnu++20 -O2 -g1 -Wall -Wextra -Wno-unused-parameter -Werror -fopenmp -Iinclude)
mkdir -p "$OUT"
# name:source:extra flags (only the dotprod file gets Armv8.2 dotprod instructions)
UNITS=(
  "gemv:src/kernels/gemv.cpp:"
  "isa:src/kernels/isa.cpp:"
  "scalar:src/kernels/kernels_scalar.cpp:"
  "neon:src/kernels/kernels_neon.cpp:"
  "neon_dotprod:src/kernels/kernels_neon_dotprod.cpp:-march=armv8.2-a+dotprod"
  "kernels_test:tests/core/kernels_test.cpp:-I$GTEST/include"
)
compile() {  # name:source:flags -> $OUT/name.o, rebuilt when the source or a header is newer
  local name=${1%%:*} rest=${1#*:}
  local src=${rest%%:*} extra=${rest#*:}
  local obj="$OUT/$name.o"
  if [ -f "$obj" ] && [ -z "$(find "$src" src/kernels include/treemesh/kernels tests/core/kernel_test_util.hpp -newer "$obj" -print -quit)" ]; then
    return 0
  fi
  # shellcheck disable=SC2086
  "${launch[@]}" "$CXX" "${FLAGS[@]}" $extra -c "$src" -o "$obj"
}
if [ ! -f "$OUT/libgtest_arm.a" ]; then
  echo "test-arm: building GoogleTest for aarch64"
  "${launch[@]}" "$CXX" -std=gnu++20 -O2 -I"$GTEST/include" -I"$GTEST" -c "$GTEST/src/gtest-all.cc" -o "$OUT/gtest-all.o"
  "${launch[@]}" "$CXX" -std=gnu++20 -O2 -I"$GTEST/include" -c "$GTEST/src/gtest_main.cc" -o "$OUT/gtest_main.o"
  aarch64-linux-gnu-ar rcs "$OUT/libgtest_arm.a" "$OUT/gtest-all.o" "$OUT/gtest_main.o"
fi
echo "test-arm: compiling the kernels and their test for aarch64"
pids=()
for u in "${UNITS[@]}"; do
  compile "$u" &
  pids+=($!)
  if [ ${#pids[@]} -ge 2 ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p"; done
objs=()
for u in "${UNITS[@]}"; do objs+=("$OUT/${u%%:*}.o"); done
"$CXX" -fopenmp -pthread "${objs[@]}" "$OUT/libgtest_arm.a" -o "$OUT/kernels_test"
for cpu in max cortex-a53; do
  echo "test-arm: qemu-aarch64 -cpu $cpu"
  qemu-aarch64 -cpu "$cpu" -L /usr/aarch64-linux-gnu "$OUT/kernels_test" --gtest_brief=1 "$@"
done
