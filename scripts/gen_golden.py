"""Generates the golden fixtures in tests/fixtures/golden/ with Gymnasium (run by hand, not by CI).

Each fixture is a valid `launcher env-replay` input (env, qpos, qvel, actions) plus what Gymnasium
produced from it: `expected_obs0` for the state as set and `expected` = one {obs, reward, terminated}
per step, ending at a termination. The Rust golden test replays every fixture and compares.

Needs: pip install mujoco==3.17.0 gymnasium==1.2.2
Usage: python3 scripts/gen_golden.py
"""
import json
import pathlib

import gymnasium as gym
import mujoco
import numpy as np

assert mujoco.__version__ == "3.17.0", mujoco.__version__
assert gym.__version__.startswith("1."), gym.__version__

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "golden"
GYM_IDS = {"half_cheetah": "HalfCheetah-v5", "ant": "Ant-v5", "hopper": "Hopper-v5"}


def random_actions(amplitude):
    return lambda rng, steps, dim: rng.uniform(-amplitude, amplitude, size=(steps, dim))


def smooth_actions(amplitude):
    # Sinusoids with random frequency and phase per joint: a gait-like, slowly varying signal.
    def actions(rng, steps, dim):
        t = np.arange(steps)[:, None] * 0.05
        freq = rng.uniform(0.5, 3.0, size=dim)
        phase = rng.uniform(0, 2 * np.pi, size=dim)
        return amplitude * np.sin(2 * np.pi * freq * t + phase)
    return actions


def record(env_name, seed, actions_fn, steps, state=None):
    env = gym.make(GYM_IDS[env_name])
    obs0, _ = env.reset(seed=seed)
    u = env.unwrapped
    if state is not None:
        u.set_state(*state)
        obs0 = u._get_obs()
    qpos, qvel = u.data.qpos.copy(), u.data.qvel.copy()
    actions = actions_fn(np.random.default_rng(seed), steps, u.model.nu)
    expected = []
    for a in actions:
        obs, reward, terminated, _, _ = env.step(a)
        expected.append({"obs": obs.tolist(), "reward": float(reward), "terminated": bool(terminated)})
        if terminated:
            break
    return {
        "env": env_name,
        "qpos": qpos.tolist(),
        "qvel": qvel.tolist(),
        "actions": actions[: len(expected)].tolist(),
        "generator": f"gymnasium {gym.__version__} {GYM_IDS[env_name]}, mujoco {mujoco.__version__}, reset seed {seed}",
        "expected_obs0": obs0.tolist(),
        "expected": expected,
    }


def compact(x):
    # Expected values: 12 significant digits is far below the 1e-6 tolerance and halves the size.
    if isinstance(x, float):
        return float(f"{x:.12g}")
    if isinstance(x, list):
        return [compact(v) for v in x]
    if isinstance(x, dict):
        return {k: compact(v) for k, v in x.items()}
    return x


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    cases = {
        "half_cheetah_random_s0": ("half_cheetah", 0, random_actions(1.0), 300, None),
        "half_cheetah_random_s1": ("half_cheetah", 1, random_actions(1.0), 300, None),
        "half_cheetah_smooth_s2": ("half_cheetah", 2, smooth_actions(0.9), 300, None),
        # Full-range random actions make the ant jump out of its healthy z range (> 1 m) within
        # tens of steps: one such episode tests termination, gentler actions give long ones.
        "ant_random_s0": ("ant", 0, random_actions(1.0), 300, None),
        "ant_random_s1": ("ant", 1, random_actions(0.3), 300, None),
        "ant_smooth_s2": ("ant", 2, smooth_actions(0.3), 300, None),
        "ant_smooth_s3": ("ant", 3, smooth_actions(0.3), 300, None),
    }
    # Dropped from 1.5 m: starts unhealthy, so the first step terminates.
    drop = np.array([0, 0, 1.5, 1, 0, 0, 0, 0, 1, 0, -1, 0, -1, 0, 1], dtype=float)
    cases["ant_dropped_s4"] = ("ant", 4, random_actions(1.0), 50, (drop, np.zeros(14)))
    # Hopper falls (terminates when unhealthy): full-range random actions within tens of steps, gentler
    # ones later; one start tilted past the ±0.2 rad torso angle terminates on its first step.
    cases["hopper_random_s0"] = ("hopper", 0, random_actions(1.0), 300, None)
    cases["hopper_random_s1"] = ("hopper", 1, random_actions(0.3), 300, None)
    cases["hopper_smooth_s2"] = ("hopper", 2, smooth_actions(0.5), 300, None)
    cases["hopper_smooth_s3"] = ("hopper", 3, smooth_actions(0.2), 300, None)
    # Small actions keep it up for hundreds of steps (seed 0: it falls at step 340; 400 allowed).
    cases["hopper_gentle_s0"] = ("hopper", 0, random_actions(0.1), 400, None)
    # A fast start: |qvel| > 10 is clipped in the observation (not in the state).
    fast = (np.array([0, 1.25, 0, 0, 0, 0], dtype=float), np.array([12.0, -11.0, 0.1, 15.0, -14.0, 20.0]))
    cases["hopper_fast_s4"] = ("hopper", 4, random_actions(1.0), 100, fast)
    tilted = (np.array([0, 1.25, 0.25, 0, 0, 0], dtype=float), np.zeros(6))
    cases["hopper_tilted_s5"] = ("hopper", 5, random_actions(1.0), 50, tilted)
    for name, (env_name, seed, fn, steps, state) in cases.items():
        fx = record(env_name, seed, fn, steps, state)
        fx["expected_obs0"] = compact(fx["expected_obs0"])
        fx["expected"] = compact(fx["expected"])
        path = OUT / f"{name}.json"
        path.write_text(json.dumps(fx, separators=(",", ":")) + "\n")
        ends = "terminated" if fx["expected"][-1]["terminated"] else "ran out of actions"
        print(f"{path.name}: {len(fx['expected'])} steps, {ends}")


if __name__ == "__main__":
    main()
