#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Sets up what is missing, builds, and runs the main demo:
#   1. the shipped CMoE policy (models/cmoe_dagger_harness.cmoe, trained on the kinematic
#      harness by DAgger on the reactive gait: models/README.md) on the paper's runway
#      benchmark, with the reactive gait it imitates (at the training task's 0.7 m/s) and
#      the terrain-aware scripted gait in the same run as references, and its batch-1
#      inference latency;
#   2. an official-size CMoE policy saved and loaded in both file encodings, run on an
#      observation, with its batch-1 latency.
#
#   bash tools/run_demo.sh [--robots N]     N robots per terrain (default 100)
set -euo pipefail
cd "$(dirname "$0")/.."

robots=100
case "$#:${1:-}" in
  0:) ;;
  2:--robots) robots=$2 ;;
  *) echo "usage: bash tools/run_demo.sh [--robots N]" >&2; exit 2 ;;
esac

bash tools/setup_deps.sh build
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j"$jobs" --target policy_inference cmoe_benchmark
model=models/cmoe_dagger_harness.cmoe
terrains=flat,slope,stairs_up,stairs_down,discrete,gap,hurdle,mix1,mix2

echo "== the shipped CMoE policy on the benchmark =="
build/release/tools/cmoe_benchmark "$model" --terrains "$terrains" --robots "$robots" --threads "$jobs"
echo "== the reactive gait it imitates, the same runways =="
build/release/tools/cmoe_benchmark --controller reactive --gait speed=0.7 --gait swing_speed=3 --terrains "$terrains" --robots "$robots" --threads "$jobs"
echo "== the terrain-aware scripted gait, the same runways =="
build/release/tools/cmoe_benchmark --controller aware --terrains "$terrains" --robots "$robots" --threads "$jobs"
echo "== the shipped policy's inference =="
build/release/examples/policy_inference/policy_inference "$model"
echo "== an official-size CMoE policy =="
mkdir -p build/demo
build/release/examples/policy_inference/policy_inference --make build/demo
