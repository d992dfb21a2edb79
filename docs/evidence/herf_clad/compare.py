"""The table of docs/evidence/herf_clad/README.md from its runs, and run directories `launcher plot` reads.

Usage: python3 compare.py PEER_DIR OURS_DIR PLOT_DIR
  PEER_DIR: clad_<agent>_seed<k>.jsonl and .log from scripts/peers/clad_herf.py
  OURS_DIR: slots{25,50}_<agent>_seed<k>/metrics.jsonl from `launcher run ... --inline`
  PLOT_DIR: gets clad_<agent>_seed<k>/metrics.jsonl (env_steps, eval/return, wall_s) and a copy of ours
"""
import glob
import json
import os
import re
import shutil
import sys

AGENTS = ["diayn", "retrain", "curriculum"]
# Ours at selection and before training (each task's selected skill validated before any update,
# 5 episodes; seed 0, 25 inputs): the skill scores of docs/evidence/herf_apart "Before training".
OURS_SCORES = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                           "../herf_apart/before_training/together_5_episodes/herf_{}/skill_scores.json")


def ours_references(agent):
    """(selection, before training): the means over tasks the report shows for these skill scores."""
    doc = json.load(open(OURS_SCORES.format(agent)))
    picked = [doc["scores"][i][a["source"]] for i, a in enumerate(doc["assignment"])]
    return sum(picked) / len(picked), sum(doc["fresh"]) / len(doc["fresh"])


def seeds(pattern):
    return sorted(int(re.search(r"seed(\d+)", p).group(1)) for p in glob.glob(pattern))


def peer_selection(log):
    """CLAD's `_match_best_skills` allocates a skill per reward slot with the sum of 2 rollouts' returns."""
    sums = [float(m) for m in re.findall(r"Allocating skill \d+ with reward fn \d+ with retrun (\S+)", open(log).read())]
    assert len(sums) == 50, f"{log}: {len(sums)} allocations"
    return sum(sums) / len(sums) / 2


def row(agent, run, selection, before, after):
    """A table row; values below half the before-training value in bold."""
    shown = " / ".join(f"**{v:.0f}**" if v < before / 2 else f"{v:.0f}" for v in after[4::5])
    below = sum(v < before / 2 for v in after), sum(v < selection / 2 for v in after)
    return (f"| {agent} | {run} | {selection:.1f} | {before:.1f} | {shown} | {min(after):.0f} | "
            f"{sum(after) / len(after):.0f} | {below[0]} / {below[1]} of 20 |")


def main(peer_dir, ours_dir, plot_dir):
    os.makedirs(plot_dir, exist_ok=True)
    print("| agent | run | selection | before training | epochs 5 / 10 / 15 / 20 | lowest, epochs 1-20 | mean, epochs 1-20 | validations below half of before training / of selection |")
    print("|---|---|---|---|---|---|---|---|")
    means = {}
    for agent in AGENTS:
        for seed in seeds(os.path.join(peer_dir, f"clad_{agent}_seed*.jsonl")):
            name = f"clad_{agent}_seed{seed}"
            rows = [json.loads(l) for l in open(os.path.join(peer_dir, name + ".jsonl"))]
            assert [r["epoch"] for r in rows] == list(range(21)), f"{name}: not 20 epochs validated every epoch"
            before, after = rows[0]["herf"], [r["herf"] for r in rows[1:]]
            sel = peer_selection(os.path.join(peer_dir, name + ".log"))
            # Updates 1000…19000: CLAD's epochs 1-19, ours 2-20 (ours' epoch 1 fills the replay buffer).
            means.setdefault((agent, "CLAD"), []).append(sum(after[:19]) / 19)
            print(row(agent, f"CLAD, seed {seed}", sel, before, after))
            os.makedirs(os.path.join(plot_dir, name), exist_ok=True)
            with open(os.path.join(plot_dir, name, "metrics.jsonl"), "w") as f:
                for r in rows:
                    # CLAD fills its pool (min_pool_size, 1000 steps) before epoch 0; ours in epoch 1. At
                    # equal env steps both have made the same number of updates (env steps − 1000).
                    f.write(json.dumps({"epoch": r["epoch"], "env_steps": 1000 * (r["epoch"] + 1),
                                        "eval/return": r["herf"], "time/wall_s": r["seconds"]}) + "\n")
            with open(os.path.join(plot_dir, name, "config.toml"), "w") as f:
                f.write(f"seed = {seed}\n")
        for slots in (25, 50):
            for seed in seeds(os.path.join(ours_dir, f"slots{slots}_{agent}_seed*")):
                name = f"slots{slots}_{agent}_seed{seed}"
                rows = [json.loads(l) for l in open(os.path.join(ours_dir, name, "metrics.jsonl"))]
                after = [r["eval/return"] for r in rows if "eval/return" in r]
                assert len(after) == 20, f"{name}: {len(after)} validations"
                means.setdefault((agent, f"ours, {slots} inputs"), []).append(sum(after[1:]) / 19)
                print(row(agent, f"ours, {slots} inputs, seed {seed}", *ours_references(agent), after))
                if slots == 50:
                    dst = os.path.join(plot_dir, name)
                    os.makedirs(dst, exist_ok=True)
                    for f in ("metrics.jsonl", "config.toml"):
                        shutil.copy(os.path.join(ours_dir, name, f), dst)
    print()
    print("| agent | mean over the seeds of validations after 1000…19000 updates: CLAD | ours, 25 inputs | ours, 50 inputs | CLAD − ours, 50 inputs |")
    print("|---|---|---|---|---|")
    for agent in AGENTS:
        m = {k: (sum(v) / len(v), len(v)) for (a, k), v in means.items() if a == agent}
        cell = lambda k: f"{m[k][0]:.0f} ({m[k][1]} seeds)"  # noqa: E731
        print(f"| {agent} | {cell('CLAD')} | {cell('ours, 25 inputs')} | {cell('ours, 50 inputs')} | "
              f"{m['CLAD'][0] - m['ours, 50 inputs'][0]:+.0f} |")


if __name__ == "__main__":
    main(*sys.argv[1:4])
