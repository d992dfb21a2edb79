#!/usr/bin/env bash
# Run from the repository root, with the machine to itself: bash docs/bench/policy_lag/stage.sh
# Thesis shapes, inline against one actor process with the evaluator (lag 0 and the default 1): wall per
# epoch, updates/s, learner waits; 20 epochs (validations at 10 and 20, as the thesis configs do).
set -euo pipefail
L=${LAUNCHER:-target/release/launcher}
out=${OUT:-$HOME/runs/lagbench}/stage; rm -rf $out; mkdir -p $out
for env in half_cheetah ant; do
  C=configs/diayn_$env.toml
  S="--set train.epochs=20 --set train.checkpoint_every=10"
  $L run $C --run-dir $out/$env-inline $S --inline >/dev/null 2>&1
  $L run $C --run-dir $out/$env-lag0 $S --actors 1 --set train.policy_lag=0 >/dev/null 2>&1
  $L run $C --run-dir $out/$env-lag1 $S --actors 1 --set train.policy_lag=1 >/dev/null 2>&1
done
$L bench-learner --seconds 20 > $out/bench_learner.txt 2>&1
python3 - <<'PY'
import json, os
out = os.environ.get('OUT', os.path.expanduser('~/runs/lagbench')) + '/stage'
for env in ['half_cheetah', 'ant']:
    for arm in ['inline', 'lag0', 'lag1']:
        d = f'{out}/{env}-{arm}'
        ms = [json.loads(l) for l in open(f'{d}/metrics.jsonl')]
        s = json.load(open(f'{d}/summary.json'))
        epoch_s = [1000 / m['time/sps'] for m in ms[1:]]
        ups = sum(m['time/ups'] for m in ms[1:]) / len(ms[1:])
        wait = sum(m['time/wait_s'] for m in ms[1:])
        print(f"{env:12s} {arm:6s} wall {s['wall_s']:6.1f} s  train epoch {sum(epoch_s) / len(epoch_s):5.2f} s  updates/s {ups:6.1f}  waiting {100 * wait / sum(epoch_s):4.1f} %  updates {s['updates']}")
print(open(f'{out}/bench_learner.txt').read())
PY
