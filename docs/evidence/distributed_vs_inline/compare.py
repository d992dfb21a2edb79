"""Every arm against the inline run of the same seed: per-seed values, the mean paired difference and
its 95 % percentile-bootstrap interval (the seeds' differences resampled, 50 000 times, numpy seed 0),
and whether the arm's metrics are the inline run's bit for bit (every key but time/*).
Usage: python3 compare.py [DIR]   (DIR holds ARM/seedS/; default: beside this file)"""
import json, os, sys
import numpy as np

root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
ARMS = ["lockstep", "lag1_actors1", "lag1_actors2", "lag100_actors1", "lag100_actors2"]


def load(arm, seed):
    d = f"{root}/{arm}/seed{seed}"
    if not os.path.exists(f"{d}/summary.json"):
        return None
    lines = [json.loads(l) for l in open(f"{d}/metrics.jsonl")]
    summary = json.load(open(f"{d}/summary.json"))
    if summary["status"] != "finished":
        return None
    evals = [m for m in lines if m.get("eval/return") is not None]
    return dict(
        final=evals[-1]["eval/return"],
        last5=float(np.mean([m["eval/return"] for m in evals[-5:]])),
        acc=evals[-1]["eval/disc_accuracy"],
        wall=summary["wall_s"],
        metrics=[{k: v for k, v in m.items() if not k.startswith("time/")} for m in lines],
    )


rng = np.random.default_rng(0)


def interval(d, reps=50000):
    d = np.array(d)
    means = d[rng.integers(0, len(d), (reps, len(d)))].mean(1)
    return d.mean(), np.percentile(means, 2.5), np.percentile(means, 97.5)


seeds = [s for s in range(10) if load("inline", s)]
inline = {s: load("inline", s) for s in seeds}
print(f"inline, seeds {seeds}: " + ", ".join(f"{k} {[round(inline[s][k], 3) for s in seeds]}" for k in ["final", "last5", "acc", "wall"]))
for arm in ARMS:
    runs = {s: load(arm, s) for s in seeds}
    paired = [s for s in seeds if runs[s]]
    if not paired:
        continue
    same = [s for s in paired if runs[s]["metrics"] == inline[s]["metrics"]]
    print(f"\n{arm}: seeds {paired}; metrics identical to inline on seeds {same}")
    for k in ["final", "last5", "acc", "wall"]:
        d = [runs[s][k] - inline[s][k] for s in paired]
        m, lo, hi = interval(d)
        print(f"  {k:6s} {[round(runs[s][k], 3) for s in paired]}  − inline: {m:+.3f} [{lo:+.3f}, {hi:+.3f}]  per seed {[round(x, 3) for x in d]}")
