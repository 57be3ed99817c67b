#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Sets up what is missing, builds, and runs the main demo: an official-size CMoE policy saved and
# loaded in both file encodings, run on an observation, with its batch-1 latency.
set -euo pipefail
cd "$(dirname "$0")/.."

bash tools/setup_deps.sh build
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j"$jobs" --target policy_inference
mkdir -p build/demo
build/release/examples/policy_inference/policy_inference --make build/demo
