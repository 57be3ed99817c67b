#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Imitation of the reactive gait by DAgger, offline: the rounds that made the shipped DAgger
# policy (models/README.md), each step skipped where its output exists, so that an interrupted
# run picks up where it stopped.
#
#   bash tools/dagger.sh [--build DIR] [--out DIR] [--rounds K] [--from MODEL] [--recipe flat|rough]
#                        [--seed S] [--expert-gait NAME=VALUE]... [--expert-label torque|targets|shooting]
#                        [--expert-label-bandwidth W] [--expert-label-delay 0|1] [--contrastive W]
#                        [--print] [--toy]
#
# --rounds K: 0 (the clone) to 8; 7, the default, made the shipped policy (round 8 did no
# better: docs/results.md).
# --expert-gait sets a parameter of the expert's gait in every dump (cmoe_reward_probe's flag of
# the same name). The chain starts from swing_floor=0, the expert of the shipped policy's labels
# (the reactive gait's default is now 0.02); --expert-gait swing_floor=0.02 runs it with the
# floor (docs/results.md, "DAgger with the swing floor in the expert").
# --expert-label, --expert-label-bandwidth and --expert-label-delay choose the expert's labels
# in every dump (cmoe_reward_probe's flags of the same names; torque labels by default): `cmoe_benchmark
# --controller expert` with the same flags measures what they do as actions.
# --contrastive W adds W times CMoE's contrastive loss to every fit (tools/fit_policy.py; the
# CMoE update's weight is 1; CMoE models only): the shipped policy was fitted without it.
# --recipe rough trains on stairs and mixed terrain too. The expert climbs (reactive_aware=1,
# its swing floor left at the gait's default, 0.02); the clone's data add its noisy episodes
# up stairs and on mix2; every round's dumps hold the model's episodes up stairs and on mix2
# beside flat ground and the slope (as many episodes per round as the flat recipe: the table
# below); each model is also benchmarked up stairs and on mix2 at difficulty 0.3 (risers of
# 0.10 m), where the expert passes most runways: OUT/<model>.rough.bench. Its dumps are named
# by terrain (dgK_stairs_up.bin).
# --seed S (default 0, the shipped policy's) draws another chain: every dump's episodes from
# seeds 1000 S on from the table's, every fit's held-out episodes and batches from seed S.
# --print lists the commands instead of running them; --toy runs the same chain at a size that
# only checks it runs (6 episodes of 60 steps per dump, one epoch per fit, 4 robots for 2 s).
#
#   clone     the noisy expert's own states (512 episodes of the training task on flat ground,
#             noise of std 0.2 on its actions, the labels its noise-free commands), fitted from
#             MODEL (default models/cmoe_small_harness.cmoe: the network's shape and the
#             estimators it keeps) for 10 epochs: OUT/en1.bin, OUT/me.cmoe
#   round k   the last model run on the training task (the episodes in the table below), the
#             states it visits labelled by the expert (OUT/dgK.bin; dgKf.bin and dgKs.bin for
#             flat ground and the slope), and the model fitted again, from itself, on every
#             dump so far: OUT/mdK.cmoe
#
# After each model, its benchmark on flat ground and the slope (100 robots, one thread) goes
# to OUT/<model>.bench. The probe and the benchmark are deterministic for the same arguments;
# the fit is PyTorch's on the CPU with OMP_NUM_THREADS=2 (tools/fit_policy.py, --seed 0),
# whose last bits depend on the BLAS it runs on (the fit's log names it; with the reference
# BLAS the fits are about four times slower than with OpenBLAS: tools/setup_deps.sh train).
# The dumps take about 2 GB by round 7; the clone and 7 rounds take about 23 minutes on two
# cores with OpenBLAS, the fits growing with the data set.
set -euo pipefail
cd "$(dirname "$0")/.."

build=build/release out=runs/dagger rounds=7 from=models/cmoe_small_harness.cmoe print=0 toy=0 recipe=flat seed=0
gait=() labels=() fit_flags=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --from) from=$2; shift 2 ;;
    --expert-gait) gait+=(--expert-gait "$2"); shift 2 ;;
    --expert-label|--expert-label-bandwidth|--expert-label-delay) labels+=("$1" "$2"); shift 2 ;;
    --contrastive) fit_flags=(--contrastive "$2"); shift 2 ;;
    --recipe) recipe=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --print) print=1; shift ;;
    --toy) toy=1; shift ;;
    -h|--help) awk 'NR > 2 { if (!/^#/) exit; print }' "$0"; exit 0 ;;
    *) echo "dagger.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done

# round k: its dumps ("seed episodes steps terrain difficulty", separated by ';') | epochs |
# the fit's learning rate
table=(
  "2 256 500 flat 0|8|1e-3"
  "3 256 500 flat 0|8|1e-3"
  "4 256 500 flat 0|8|1e-3"
  "5 256 500 flat 0|6|1e-3"
  "7 192 1000 flat 0;8 128 1000 slope 0.5|5|1e-3"
  "9 192 1000 flat 0;10 128 1000 slope 0.5|4|5e-4"
  "11 192 1000 flat 0;12 128 1000 slope 0.5|3|5e-4"
  "13 192 1000 flat 0;14 128 1000 slope 0.5|3|5e-4"
)
# the rough recipe: the same rounds and fits, the episodes shared with stairs up and mix2
rough_table=(
  "2 160 500 flat 0;21 64 500 stairs_up 0.3;22 32 500 mix2 0.3|8|1e-3"
  "3 160 500 flat 0;31 64 500 stairs_up 0.3;32 32 500 mix2 0.3|8|1e-3"
  "4 160 500 flat 0;41 64 500 stairs_up 0.3;42 32 500 mix2 0.3|8|1e-3"
  "5 160 500 flat 0;51 64 500 stairs_up 0.3;52 32 500 mix2 0.3|6|1e-3"
  "7 128 1000 flat 0;8 64 1000 slope 0.5;71 80 1000 stairs_up 0.3;72 48 1000 mix2 0.3|5|1e-3"
  "9 128 1000 flat 0;10 64 1000 slope 0.5;91 80 1000 stairs_up 0.3;92 48 1000 mix2 0.3|4|5e-4"
  "11 128 1000 flat 0;12 64 1000 slope 0.5;111 80 1000 stairs_up 0.3;112 48 1000 mix2 0.3|3|5e-4"
  "13 128 1000 flat 0;14 64 1000 slope 0.5;131 80 1000 stairs_up 0.3;132 48 1000 mix2 0.3|3|5e-4"
)
case "$recipe" in
  flat) ;;
  rough) table=("${rough_table[@]}") ;;
  *) echo "dagger.sh: --recipe: flat or rough, not '$recipe'" >&2; exit 2 ;;
esac
# the expert: the flat recipe's without the swing floor, the rough recipe's with it (the gait's
# default, 0.02: without it the gait passes none of the stairs) and reactive_aware; then the
# --expert-gait settings
if [ "$recipe" = rough ]; then gait=(--expert-gait reactive_aware=1 "${gait[@]}")
else gait=(--expert-gait swing_floor=0 "${gait[@]}")
fi
if ! [[ "$seed" =~ ^[0-9]+$ ]] || [ "$seed" -gt 1000000 ]; then
  echo "dagger.sh: --seed: an integer in [0, 1000000], not '$seed'" >&2
  exit 2
fi
[ "$seed" = 0 ] || fit_flags+=(--seed "$seed")
if ! [[ "$rounds" =~ ^[0-9]+$ ]] || [ "$rounds" -gt "${#table[@]}" ]; then
  echo "dagger.sh: --rounds: 0 to ${#table[@]}" >&2
  exit 2
fi
for t in cmoe_reward_probe cmoe_benchmark; do
  if [ "$print" = 0 ] && [ ! -x "$build/tools/$t" ]; then
    echo "dagger.sh: $build/tools/$t missing; build it first:" >&2
    echo "  cmake -S . -B $build -DCMAKE_BUILD_TYPE=Release && cmake --build $build -j2 --target cmoe_reward_probe cmoe_benchmark" >&2
    exit 2
  fi
done
[ "$print" = 1 ] || mkdir -p "$out"
export OMP_NUM_THREADS=2 OMP_WAIT_POLICY=passive
probe=("$build/tools/cmoe_reward_probe" --disturbances off --expert-kind reactive --std 0.2 "${gait[@]}" "${labels[@]}")
bench=(--robots 100 --terrains flat,slope --threads 1)
rough_bench=(--robots 100 --terrains stairs_up,mix2 --difficulty 0.3 --threads 1)
if [ "$toy" = 1 ]; then
  bench=(--robots 4 --seconds 2 --terrains flat,slope --threads 1)
  rough_bench=(--robots 4 --seconds 2 --terrains stairs_up,mix2 --difficulty 0.3 --threads 1)
fi

fit() {  # from dumps to epochs [fit_policy flags]
  local from=$1 dumps=$2 to=$3 epochs=$4
  shift 4
  [ "$toy" = 1 ] && epochs=1
  if [ "$print" = 1 ]; then
    echo "/usr/bin/python3 tools/fit_policy.py $from $dumps $to --epochs $epochs --batch 512 $*"
    echo "$build/tools/cmoe_benchmark $to ${bench[*]}"
    [ "$recipe" = rough ] && echo "$build/tools/cmoe_benchmark $to ${rough_bench[*]}"
    return 0
  fi
  if [ -f "$to" ]; then echo "dagger.sh: $to fitted"; return 0; fi
  rm -f "$to.part"
  # (exit status 1 with the model written: the training mse ended above the start's, as it
  # may from a model already fitted to most of the data; the model is still the round's)
  local status=0
  /usr/bin/python3 tools/fit_policy.py "$from" "$dumps" "$to.part" --epochs "$epochs" --batch 512 "$@" > "$to.fit.log" || status=$?
  if [ "$status" = 77 ]; then
    echo "dagger.sh: torch is not importable (python3-torch)" >&2
    exit 77
  fi
  if [ "$status" -gt 1 ] || [ ! -f "$to.part" ]; then
    echo "dagger.sh: fitting $to failed (see $to.fit.log)" >&2
    return 1
  fi
  mv "$to.part" "$to"
  tail -n 2 "$to.fit.log" | head -n 1
  benchmark "$to" "$to.bench" "${bench[@]}"
  [ "$recipe" = flat ] || benchmark "$to" "$to.rough.bench" "${rough_bench[@]}"
}
benchmark() {  # model table cmoe_benchmark-args... (the table written whole, then named: a
  local model=$1 file=$2  # reader never sees half of one)
  shift 2
  "$build/tools/cmoe_benchmark" "$model" "$@" > "$file.part"
  mv "$file.part" "$file"
  tail -n 2 "$file"
}
dump() {  # file log probe-args...
  local file=$1 log=$2
  shift 2
  local args=("$@")
  if [ "$toy" = 1 ]; then  # (the episodes' and steps' values replaced)
    local steps=0
    for ((i = 0; i + 1 < ${#args[@]}; ++i)); do
      case "${args[$i]}" in --episodes) args[$((i + 1))]=6 ;; --steps) args[$((i + 1))]=60; steps=1 ;; esac
    done
    [ "$steps" = 1 ] || args+=(--steps 60)
  fi
  set -- "${args[@]}"
  if [ "$print" = 1 ]; then echo "${probe[*]} $* --dump-labels $file"; return 0; fi
  [ -f "$file" ] && return 0
  "${probe[@]}" "$@" --dump-labels "$file.part" > "$log" || { echo "dagger.sh: the probe failed (see $log)" >&2; return 1; }
  mv "$file.part" "$file"
}

dump "$out/en1.bin" "$out/en1.log" --episodes 512 --seed $((1000 * seed + 1)) --dump-noisy
dumps=$out/en1.bin
if [ "$recipe" = rough ]; then  # (the expert's own climbs)
  dump "$out/en1_stairs_up.bin" "$out/en1_stairs_up.log" --episodes 192 --seed $((1000 * seed + 101)) --terrain stairs_up --difficulty 0.3 --dump-noisy
  dump "$out/en1_mix2.bin" "$out/en1_mix2.log" --episodes 96 --seed $((1000 * seed + 102)) --terrain mix2 --difficulty 0.3 --dump-noisy
  dumps=$dumps,$out/en1_stairs_up.bin,$out/en1_mix2.bin
fi
fit "$from" "$dumps" "$out/me.cmoe" 10 "${fit_flags[@]}"
model=$out/me.cmoe
for ((k = 1; k <= rounds; ++k)); do
  IFS='|' read -r runs epochs lr <<< "${table[$((k - 1))]}"
  IFS=';' read -r -a parts <<< "$runs"
  for p in "${parts[@]}"; do
    read -r dseed episodes steps terrain difficulty <<< "$p"
    name=dg$k
    if [ "$recipe" = rough ]; then name=${name}_$terrain
    elif [ "${#parts[@]}" -gt 1 ]; then name=$name${terrain:0:1}  # (dg5f, dg5s: flat, slope)
    fi
    dump "$out/$name.bin" "$out/$name.log" --episodes "$episodes" --steps "$steps" --seed $((1000 * seed + dseed)) \
      --terrain "$terrain" --difficulty "$difficulty" --policy "$model"
    dumps=$dumps,$out/$name.bin
  done
  fit "$model" "$dumps" "$out/md$k.cmoe" "$epochs" --lr "$lr" "${fit_flags[@]}"
  model=$out/md$k.cmoe
done
[ "$print" = 1 ] || echo "dagger.sh: $model"
