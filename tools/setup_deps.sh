#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Installs the Debian/Ubuntu packages a task needs, or says exactly what to install.
#
#   tools/setup_deps.sh build    compiler, CMake, Eigen, nlohmann-json, doctest
#   tools/setup_deps.sh test     build + clang (the sanitizer build) + python (the tools' tests)
#                                + MuJoCo (the MuJoCo adapter's tests)
#   tools/setup_deps.sh mujoco   MuJoCo 2.2.2 and the qhull headers its CMake package needs
#   tools/setup_deps.sh python   PyTorch, NumPy, scikit-learn and Matplotlib: the fixture
#                                generators in tools/golden/ and the analysis plots
#   tools/setup_deps.sh train    build + python + OpenBLAS: tools/dagger.sh and tools/fit_policy.py
#                                (PyTorch's matrix products on OpenBLAS instead of the reference
#                                BLAS make the fits about four times faster)
#
# As root it runs apt-get; otherwise it prints the apt-get line and exits 1 when something is
# missing. Nothing is installed when everything is already there.
set -euo pipefail

want=()
for group in "$@"; do
  case "$group" in
    build) want+=(cmake make g++ libeigen3-dev nlohmann-json3-dev doctest-dev) ;;
    test) want+=(cmake make g++ libeigen3-dev nlohmann-json3-dev doctest-dev clang python3-torch
                 python3-numpy python3-sklearn python3-matplotlib libmujoco-dev libqhull-dev) ;;
    python) want+=(python3-torch python3-numpy python3-sklearn python3-matplotlib) ;;
    mujoco) want+=(libmujoco-dev libqhull-dev) ;;
    train) want+=(cmake make g++ libeigen3-dev nlohmann-json3-dev doctest-dev python3-torch python3-numpy
                  python3-sklearn python3-matplotlib libopenblas0) ;;
    bench) want+=(cmake make g++ libeigen3-dev nlohmann-json3-dev doctest-dev libtorch-dev libopenblas-dev) ;;
    *) echo "setup_deps.sh: unknown group '$group' (build, test, python, train, bench, mujoco)" >&2; exit 2 ;;
  esac
done

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

if ! command -v dpkg-query >/dev/null 2>&1; then
  echo "setup_deps.sh: not a Debian/Ubuntu system; install: ${want[*]}" >&2
  exit 0
fi

missing=()
for p in "${want[@]}"; do
  installed "$p" || missing+=("$p")
done
# clang's sanitizer runtime is a separate package on Debian 12 (libclang-rt-dev)
if printf '%s\n' "${want[@]}" | grep -qx clang; then
  if apt-cache show libclang-rt-dev >/dev/null 2>&1 && ! installed libclang-rt-dev; then
    missing+=(libclang-rt-dev)
  fi
fi
# dedupe
if [ ${#missing[@]} -gt 0 ]; then
  mapfile -t missing < <(printf '%s\n' "${missing[@]}" | awk '!seen[$0]++')
fi

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "missing packages; run:" >&2
  echo "  sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
