#!/usr/bin/env bash
# Wall-clock of each arm with the machine to itself: the first 50 epochs of diayn.toml, seeds
# given (default 0 1), every arm in turn per seed, in RUNS (default ~/runs/dvi_wall; each run
# afresh). Prints "arm seed wall_s" lines; stop other work on the machine first.
#   bash docs/evidence/distributed_vs_inline/wall.sh [SEED ...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
launcher=${LAUNCHER:-$here/../../../target/release/launcher}
runs=${RUNS:-$HOME/runs/dvi_wall}
seeds=("${@:-0 1}")
arms=(
  "inline|--inline"
  "lockstep|--actors 1 --set train.policy_lag=0"
  "lag1_actors1|--actors 1 --set train.policy_lag=1"
  "lag1_actors2|--actors 2 --set train.policy_lag=1"
  "lag100_actors2|--actors 2 --set train.policy_lag=100"
)

for seed in ${seeds[*]}; do
  for arm in "${arms[@]}"; do
    name=${arm%%|*}; flags=${arm#*|}
    dir=$runs/$name/seed$seed
    rm -rf "$dir"
    # shellcheck disable=SC2086
    "$launcher" run "$here/diayn.toml" --run-dir "$dir" --set seed="$seed" --set train.epochs=50 $flags >/dev/null 2>&1
    echo "$name $seed $(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['wall_s'])" "$dir/summary.json")"
  done
done
