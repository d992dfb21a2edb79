"""Peer: PyPI `rliable` 1.2.0 (Agarwal et al., NeurIPS 2021) on the same committed stages the report
reads, for its section "Over seeds: means, 95 % intervals, probabilities of improvement".

`launcher report` computes these in Rust (`common::stats`); tests/tests/stats.rs checks that code
against rliable on fixed synthetic data. This script runs rliable itself on the real data: each
stage's final validation (the last `eval/return`; curriculum and distilled-only: the last
`eval/original_return`, the original discriminator's; HERF: its 25 `eval/herf/<task>` values), one run per seed, so the two can be set side by side. Point estimates must agree to
rounding; intervals, each from its own bootstrap draws, within bootstrap noise.

Usage: python3 scripts/peers/rliable_report.py RUN_DIR [--seeds 0,1,2] [--reps 50000]
  RUN_DIR holds seed<N>/<stage>/metrics.jsonl (e.g. docs/evidence/full_budget).
Prints one JSON object: per stage its per-seed values, mean and 95 % interval (the IQM from 4 runs
on, as the report); per claim P(X > Y) and its 95 % interval; HERF's stratified mean, IQM and
P(agent > random) over tasks x seeds.
"""
import argparse
import json
import os

import numpy as np
from rliable import library as rly, metrics

AGENT_STAGES = ["diayn", "retrain", "curriculum", "distilled"]
FINETUNE = ["finetune_diayn", "finetune_retrain", "finetune_curriculum", "finetune_random"]
HERF = ["herf_diayn", "herf_retrain", "herf_curriculum", "herf_random"]
CLAIMS = [("curriculum", "retrain"), ("curriculum", "distilled")] + [
    (f"{kind}_curriculum", f"{kind}_retrain") for kind in ("finetune", "herf")
] + [(f"{kind}_{a}", f"{kind}_random") for kind in ("finetune", "herf") for a in ("diayn", "retrain", "curriculum")]


# The report's headline per stage: the original discriminator's score where a stage trains on another.
KEY = {"curriculum": "eval/original_return", "distilled": "eval/original_return"}


def last_row(path, key):
    """The last metrics row holding `key` (the last validation)."""
    row = None
    with open(path) as f:
        for line in f:
            r = json.loads(line) if line.strip() else {}
            if key in r:
                row = r
    return row


def finished(run):
    try:
        return json.load(open(os.path.join(run, "summary.json")))["status"] == "finished"
    except (OSError, KeyError, ValueError):
        return False


def finals(root, seeds, stage):
    """{seed: final eval/return} and, for HERF, {seed: [the 25 task returns, sorted by task]}."""
    scalar, tasks = {}, {}
    for s in seeds:
        run = os.path.join(root, f"seed{s}", stage)
        if not finished(run):
            continue
        key = KEY.get(stage, "eval/return")
        row = last_row(os.path.join(run, "metrics.jsonl"), key)
        scalar[s] = row[key]
        herf = sorted((k, v) for k, v in row.items() if k.startswith("eval/herf/"))
        if herf:
            tasks[s] = [v for _, v in herf]
    return scalar, tasks


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--reps", type=int, default=50000)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    rs = lambda: np.random.RandomState(0)
    out = {"rliable": "1.2.0", "reps": a.reps, "stages": {}, "claims": {}, "herf": {}}
    values = {}
    for stage in AGENT_STAGES + FINETUNE + HERF:
        scalar, tasks = finals(a.root, seeds, stage)
        if not scalar:
            continue
        values[stage] = (scalar, tasks)
        x = np.array([[v] for v in scalar.values()])
        entry = {"per_seed": scalar, "mean": float(metrics.aggregate_mean(x))}
        if len(x) >= 2:
            point, ci = rly.get_interval_estimates({"x": x}, metrics.aggregate_mean, reps=a.reps, random_state=rs())
            entry["interval"] = [float(v) for v in np.ravel(ci["x"])]
        if len(x) >= 4:
            entry["iqm"] = float(metrics.aggregate_iqm(x))
        out["stages"][stage] = entry
    for xs, ys in CLAIMS:
        if xs not in values or ys not in values:
            continue
        x = np.array([[v] for v in values[xs][0].values()])
        y = np.array([[v] for v in values[ys][0].values()])
        entry = {"seeds": [len(x), len(y)], "poi": float(metrics.probability_of_improvement(x, y))}
        if len(x) >= 2 and len(y) >= 2:
            _, ci = rly.get_interval_estimates({"xy": [x, y]}, metrics.probability_of_improvement, reps=a.reps,
                                               random_state=rs())
            entry["interval"] = [float(v) for v in np.ravel(ci["xy"])]
        out["claims"][f"{xs} > {ys}"] = entry
    # HERF: runs (seeds) x tasks; the stratified bootstrap resamples seeds within each task.
    herf = {st: np.array(list(values[st][1].values())) for st in HERF if st in values and values[st][1]}
    for st, x in herf.items():
        f = lambda s: np.array([metrics.aggregate_mean(s), metrics.aggregate_iqm(s)])
        entry = {"seeds": len(x), "mean": float(metrics.aggregate_mean(x)), "iqm": float(metrics.aggregate_iqm(x))}
        if len(x) >= 2:
            _, ci = rly.get_interval_estimates({"x": x}, f, reps=min(a.reps, 5000), random_state=rs())
            entry["mean_interval"] = [float(ci["x"][0][0]), float(ci["x"][1][0])]
            entry["iqm_interval"] = [float(ci["x"][0][1]), float(ci["x"][1][1])]
        if st != "herf_random" and "herf_random" in herf:
            entry["poi_vs_random"] = float(metrics.probability_of_improvement(x, herf["herf_random"]))
        out["herf"][st] = entry
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
