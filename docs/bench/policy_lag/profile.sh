#!/usr/bin/env bash
# Run from the repository root, with the machine to itself: bash docs/bench/policy_lag/profile.sh
# Where each process of a thesis-shape stage spends its time: the stage of stage.sh (20 epochs,
# validations at 10 and 20), inline and with one actor process at the default lag, each process's
# (and, inline, each thread's) time on a core, waiting for a core (ready, on the run queue: another
# process has it) and asleep (waiting for a transition, a weight version or a validation), from the
# kernel's /proc/PID/schedstat sampled every 0.2 s; the learner's hottest functions (perf, 999 Hz,
# epochs ~5-15); the bound: bench-learner at the env's shapes (ant's from its committed checkpoint).
set -euo pipefail
L=${LAUNCHER:-target/release/launcher}
out=${OUT:-$HOME/runs/lagbench}/profile; rm -rf "$out"; mkdir -p "$out"

# sample PID OUT: until PID exits, every 0.2 s, one line per thread of PID and of its children:
# "t pid tid comm on_cpu_ns runqueue_ns".
sample() {
  local root=$1 file=$2
  while kill -0 "$root" 2>/dev/null; do
    local t; t=$(date +%s.%N)
    for p in $root $(pgrep -P "$root" || true); do
      grep -q "^$p " "$file.pids" 2>/dev/null || echo "$p $(tr '\0' ' ' < /proc/$p/cmdline 2>/dev/null)" >> "$file.pids"
      for task in /proc/$p/task/*; do
        [ -r "$task/schedstat" ] || continue
        read -r on rq _ < "$task/schedstat" 2>/dev/null || continue
        echo "$t $p ${task##*/} $(tr ' ' '_' < "$task/comm" 2>/dev/null) $on $rq"
      done
    done >> "$file"
    sleep 0.2
  done
}

for env in half_cheetah ant; do
  C=configs/diayn_$env.toml
  for arm in inline lag1; do
    mode=(--inline); [ $arm = lag1 ] && mode=(--actors 1 --set train.policy_lag=1)
    $L run $C --run-dir "$out/$env-$arm" --set train.epochs=${EPOCHS:-20} --set train.checkpoint_every=10 "${mode[@]}" \
      > "$out/$env-$arm.log" 2>&1 &
    pid=$!
    sample $pid "$out/$env-$arm.sched" &
    sampler=$!
    if [ $arm = lag1 ]; then
      # The learner process's hottest functions over ~30 s from epoch ~5.
      while ! grep -q "\"epoch\":${PERF_FROM:-5}," "$out/$env-$arm/metrics.jsonl" 2>/dev/null; do sleep 0.5; done
      learner=$(pgrep -P $pid -f -- '--namespace' | head -1)
      perf record -F 999 -p "$learner" -o "$out/$env-$arm.perf" -- sleep ${PERF_S:-30} > /dev/null 2>&1 || true
    fi
    wait $pid; wait $sampler
  done
done
$L bench-learner --seconds ${BENCH_S:-20} > "$out/bench_learner_half_cheetah.txt" 2>&1
$L bench-learner --seconds ${BENCH_S:-20} --checkpoint docs/evidence/full_budget_ant/seed0/diayn/checkpoint.ckpt --random-data \
  > "$out/bench_learner_ant.txt" 2>&1
for env in half_cheetah ant; do
  perf report -i "$out/$env-lag1.perf" --no-children --sort symbol --stdio 2>/dev/null | grep -v '^#' | grep . | head -12 \
    > "$out/$env-lag1.hot.txt" || true
done
OUT_DIR=$out python3 docs/bench/policy_lag/profile_table.py
