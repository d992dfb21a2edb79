"""Distributed (2 actor processes) vs inline DIAYN, 3 seeds each: per-seed values, the difference of the means
and its 95 % percentile-bootstrap interval (seeds resampled independently per mode, 50 000 times, numpy seed 0).
Usage: python3 compare.py [DIR]   (DIR holds inline/seed*/ and distributed/seed*/; default: beside this file)"""
import json, numpy as np
import sys, os
root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
rows={}
for mode in ['inline','distributed']:
    rows[mode]=[]
    for s in range(3):
        d=f'{root}/{mode}/seed{s}'
        m=[json.loads(l) for l in open(d+'/metrics.jsonl')]
        summ=json.load(open(d+'/summary.json'))
        ev=[r['eval/return'] for r in m if r.get('eval/return') is not None]
        ups=[r['time/ups'] for r in m[5:]]
        acc=[r.get('eval/disc_accuracy') for r in m if r.get('eval/disc_accuracy') is not None]
        rows[mode].append(dict(seed=s, final=ev[-1], last5=float(np.mean(ev[-5:])), acc=acc[-1], ups=float(np.mean(ups)), wall=summ['wall_s'], status=summ['status'], dropped=summ['dropped'], per_actor=summ.get('per_actor')))
rng=np.random.default_rng(0)
def boot_diff(a,b,reps=50000):
    a,b=np.array(a),np.array(b)
    da=a[rng.integers(0,len(a),(reps,len(a)))].mean(1); db=b[rng.integers(0,len(b),(reps,len(b)))].mean(1)
    d=da-db; return a.mean()-b.mean(), np.percentile(d,2.5), np.percentile(d,97.5)
for k in ['final','last5','acc','ups','wall']:
    a=[r[k] for r in rows['distributed']]; b=[r[k] for r in rows['inline']]
    print(k, 'distributed', [round(x,3) for x in a], 'inline', [round(x,3) for x in b], 'diff (dist-inline) %.3f [%.3f, %.3f]'%boot_diff(a,b))
