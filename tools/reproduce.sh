#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Trains Base, Vanilla MoE and CMoE with the same budget and seeds on the kinematic harness,
# then benchmarks and analyses every run and writes the comparison:
#
#   tools/reproduce.sh [--build DIR] [--out DIR] [--iterations K] [--envs N] [--seeds "1 2 3"]
#                      [--variants "base vanilla_moe cmoe"] [--robots N] [--threads T]
#                      [--jobs J] [--seconds S] [-- EXTRA cmoe_train FLAGS]
#
# Per run OUT/VARIANT/seedS/: cmoe_train's log.csv, checkpoint.cmoe and model.cmoe, and
# cmoe_analyze's analysis.json (the benchmark on the paper's terrains with --robots robots each,
# the gates' specialisation, the mixed course, the expert ablation; --seconds per episode). Then OUT/summary.md (the
# paper-style table) and OUT/training_by_variant.png from tools/summarize_runs.py, and for the
# last seed of each mixture variant its figures (tools/plot_analysis.py) in its run directory.
# A run whose model.cmoe exists is not trained again (delete it to retrain); --jobs J runs J
# trainings at once with --threads T each (J x T = the cores is what the budget assumes).
set -euo pipefail
cd "$(dirname "$0")/.."

build=build/release out=runs iterations=1500 envs=256 seeds="1 2 3" variants="base vanilla_moe cmoe"
robots=100 threads=2 jobs=1 seconds=20
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --iterations) iterations=$2; shift 2 ;;
    --envs) envs=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --variants) variants=$2; shift 2 ;;
    --robots) robots=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '3,16p' "$0"; exit 0 ;;
    *) echo "reproduce.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
for t in cmoe_train cmoe_analyze; do
  if [ ! -x "$build/tools/$t" ]; then
    echo "reproduce.sh: $build/tools/$t missing; build it first:" >&2
    echo "  cmake -S . -B $build -DCMAKE_BUILD_TYPE=Release && cmake --build $build -j2 --target cmoe_train cmoe_analyze" >&2
    exit 2
  fi
done
export OMP_WAIT_POLICY=passive

train() {  # variant seed
  local dir="$out/$1/seed$2"
  mkdir -p "$dir"
  if [ -f "$dir/model.cmoe" ]; then echo "reproduce.sh: $dir trained"; return 0; fi
  local resume=()
  [ -f "$dir/checkpoint.cmoe" ] && resume=(--resume "$dir/checkpoint.cmoe")
  "$build/tools/cmoe_train" --variant "$1" --seed "$2" --iterations "$iterations" --envs "$envs" \
    --threads "$threads" --out "$dir" --quiet "${resume[@]}" "${extra[@]}" 2> "$dir/train.log" ||
    { echo "reproduce.sh: training $dir failed (see $dir/train.log)" >&2; return 1; }
  tail -n 1 "$dir/train.log"
}

running=0
for v in $variants; do
  for s in $seeds; do
    train "$v" "$s" &
    running=$((running + 1))
    if [ "$running" -ge "$jobs" ]; then wait -n; running=$((running - 1)); fi
  done
done
wait

for v in $variants; do
  for s in $seeds; do
    dir="$out/$v/seed$s"
    [ -f "$dir/analysis.json" ] && [ "$dir/analysis.json" -nt "$dir/model.cmoe" ] && continue
    "$build/tools/cmoe_analyze" "$dir/model.cmoe" --robots "$robots" --seconds "$seconds" \
      --threads "$threads" --out "$dir" > "$dir/analyze.txt"
  done
done

/usr/bin/python3 tools/summarize_runs.py "$out"
for v in $variants; do
  [ "$v" = base ] && continue
  last=$(echo $seeds | awk '{print $NF}')
  dir="$out/$v/seed$last"
  /usr/bin/python3 tools/plot_analysis.py "$dir" --training "$dir/log.csv" || true
done
