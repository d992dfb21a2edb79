#!/usr/bin/env bash
# Runs every arm of the comparison for the seeds given (default 0-4), one run at a time, in RUNS
# (default ~/runs/distributed_vs_inline, outside the work tree), and copies each finished run's
# config, metrics and summary here. A finished run is reused; a cut one resumes.
#   bash docs/evidence/distributed_vs_inline/run.sh [SEED ...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
launcher=${LAUNCHER:-$here/../../../target/release/launcher}
runs=${RUNS:-$HOME/runs/distributed_vs_inline}
seeds=("${@:-0 1 2 3 4}")
# arm: name and launcher flags
arms=(
  "inline|--inline"
  "lockstep|--actors 1 --set train.policy_lag=0"
  "lag1_actors1|--actors 1 --set train.policy_lag=1"
  "lag1_actors2|--actors 2 --set train.policy_lag=1"
  "lag100_actors1|--actors 1 --set train.policy_lag=100"
  "lag100_actors2|--actors 2 --set train.policy_lag=100"
)
for seed in ${seeds[*]}; do
  for arm in "${arms[@]}"; do
    name=${arm%%|*}; flags=${arm#*|}
    dir=$runs/$name/seed$seed
    # shellcheck disable=SC2086
    "$launcher" run "$here/diayn.toml" --run-dir "$dir" --set seed="$seed" $flags >/dev/null
    mkdir -p "$here/$name/seed$seed"
    cp "$dir/config.toml" "$dir/metrics.jsonl" "$dir/summary.json" "$here/$name/seed$seed/"
  done
done
