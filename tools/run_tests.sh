#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Sets up what is missing and runs the whole test suite, twice:
#   1. g++, optimised (-O1), warnings as errors
#   2. clang++, AddressSanitizer + UndefinedBehaviorSanitizer, assertions on, warnings as errors
#      (the packaging and Python-tool tests, which exercise no C++ of their own, and the MuJoCo
#      adapter's tests, run in 1 only;
#      the check that every public header compiles on its own runs in 2 only, where clang
#      parses the headers in about half g++'s time; the reduced-precision kernels of the other
#      instruction sets run in 1 only, 2 runs the baseline's in the unit tests)
# Both build the unit tests as one translation unit (CMOE_UNITY_TESTS=all: about a third of the
# compile time of one per test directory, the default for a build that is changed and rebuilt).
# Both build for the baseline instruction set (CMOE_NATIVE=OFF: Eigen's AVX-512 code takes a
# quarter longer to compile) and run the reduced-precision kernels for every instruction set
# the machine runs as their own executables.
#
#   bash tools/run_tests.sh           both builds
#   bash tools/run_tests.sh --quick   the g++ build only
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
[ "${1:-}" = "--quick" ] && quick=1

bash tools/setup_deps.sh test
jobs=$(nproc 2>/dev/null || echo 2)
# where the time goes: each phase's end, in seconds since the start (after the setup)
SECONDS=0
stamp() { echo "== $1 done at ${SECONDS} s"; }

# -O1 rather than Release's -O3: the same code paths (Eigen's SIMD kernels do not depend on the
# optimisation level) in less than half the compile time (-O2 takes 1.7x -O1's); -O0 would run
# the numerical tests 10x slower
echo "== g++ optimised build =="
cmake -S . -B build/test-release -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
  -DCMAKE_CXX_COMPILER=g++ -DCMOE_WERROR=ON -DCMOE_HEADER_CHECK=OFF -DCMOE_NATIVE=OFF -DCMOE_UNITY_TESTS=all >/dev/null
cmake --build build/test-release -j"$jobs"
stamp "g++ build"
(cd build/test-release && ctest -j"$jobs" --output-on-failure)
stamp "g++ tests"

if [ "$quick" -eq 0 ]; then
  echo "== clang++ AddressSanitizer + UndefinedBehaviorSanitizer build =="
  cmake -S . -B build/asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-gline-tables-only -O1" \
    -DCMAKE_CXX_COMPILER=clang++ -DCMOE_SANITIZE=address,undefined -DCMOE_WERROR=ON \
    -DCMOE_BUILD_BENCH=OFF -DCMOE_BUILD_EXAMPLES=OFF -DCMOE_BUILD_TOOLS=OFF \
    -DCMOE_HEADER_CHECK=ON -DCMOE_EXTERNAL_TESTS=OFF -DCMOE_WITH_MUJOCO=OFF -DCMOE_NATIVE=OFF \
    -DCMOE_ISA_TESTS=OFF -DCMOE_UNITY_TESTS=all >/dev/null
  cmake --build build/asan -j"$jobs"
  stamp "clang build"
  (cd build/asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    ctest -j"$jobs" --output-on-failure)
  stamp "clang tests"
fi
echo "all tests passed"
