#!/usr/bin/env bash
# Run from the repository root, with the machine to itself: bash docs/bench/policy_lag/wait.sh
set -euo pipefail
L=${LAUNCHER:-target/release/launcher}
C=configs/diayn_half_cheetah.toml
S="--set train.epochs=5 --set train.eval_every=100 --set sac.min_replay=1000"
out=${OUT:-$HOME/runs/lagbench}/wait; rm -rf $out; mkdir -p $out
$L run $C --run-dir $out/inline $S --inline >/dev/null 2>&1
for k in 0 1 2 4 8; do $L run $C --run-dir $out/k$k $S --actors 1 --set train.policy_lag=$k >/dev/null 2>&1; done
$L run $C --run-dir $out/a2k2 $S --actors 2 --set train.policy_lag=2 >/dev/null 2>&1
python3 - <<'PY'
import json
import os; out = os.environ.get('OUT', os.path.expanduser('~/runs/lagbench')) + '/wait'
for d in ['inline','k0','k1','k2','k4','k8','a2k2']:
    ms=[json.loads(l) for l in open(f'{out}/{d}/metrics.jsonl')][1:4]
    ups=sum(m['time/ups'] for m in ms)/3
    epoch_s=sum(1000/m['time/sps'] for m in ms)/3
    wait=sum(m['time/wait_s'] for m in ms)/3
    print(f"{d:7s} updates/s {ups:6.1f}  epoch {epoch_s:5.2f} s  waiting {wait:6.3f} s ({100*wait/epoch_s:5.1f} %)")
PY
