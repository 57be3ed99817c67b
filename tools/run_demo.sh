#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Sets up what is missing, builds, and runs the main demo: an official-size CMoE expert actor
# saved and loaded in both file encodings, with its batch-1 inference latency.
set -euo pipefail
cd "$(dirname "$0")/.."

bash tools/setup_deps.sh build
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j"$jobs" --target model_roundtrip
mkdir -p build/demo
build/release/examples/model_roundtrip/model_roundtrip build/demo
