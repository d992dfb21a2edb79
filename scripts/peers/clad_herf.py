"""Peer: the thesis's own HERF (CLAD-pytorch `algos/diayn_herf.py`, class DHERF) on one of this project's
pre-trained agents, side by side with `launcher`'s HERF stage.

What is CLAD's, unchanged (imported from a checkout at the pinned commit, file hashes checked): DHERF
(`_match_best_skills`, `on_sanity_check_start`, `on_epoch_start`, `batch_eval`, `validation_epoch_end`,
`configure_optimizers`), its SAC (`algos/sac.py`: `training_step`, `on_batch_end`), GMMPolicy,
ValueFunction, MLP, the HERF reward functions, OptionWrapper, Sampler and SimpleReplayBuffer.

What this file supplies, because CLAD's pins cannot be installed (Python 3.8, torch 1.5,
pytorch-lightning 0.7.5, gym 0.7.4 / mujoco-py 0.5.7 on MuJoCo 1.31):
- the loop pytorch-lightning 0.7.5 runs around those methods (`fit`): configure_optimizers, the sanity
  check (on_sanity_check_start, then one validation at epoch 0), then per epoch on_epoch_start,
  `epoch_length` batches of `batch_size` drawn from the pool, each through training_step for optimizer 0
  then 1 (backward, step, zero_grad), on_batch_end, and validation_epoch_end after every epoch
  (`check_val_n_epoch: 1`);
- the environment: Gymnasium 1.2's HalfCheetah-v5 on MuJoCo 3.17.0 (what this project's env matches and
  its agents were trained on) behind rllab's GymEnv interface (unwrapped: no time limit, paths end at
  `max_path_length`), with mujoco-py 0.5's `model.data.qpos` and `dt` for the HERF rewards;
- the agent: this project's checkpoint (policy, Q, V and target V, as CLAD's HERF loads the whole state
  dict non-strictly, `utils/algo_selector.py`) copied into CLAD's modules, Q's input columns reordered
  (ours: obs, action, skill; CLAD's: obs, skill, action);
- `--eval-every` sets `n_epochs_eval` (CLAD: 50), a measurement only: batch_eval steps its own envs
  (one per skill), never the training env or the pool.

Usage: python3 scripts/peers/clad_herf.py CLAD_DIR CHECKPOINT OUT.jsonl [--epochs 20] [--seed 1]
  CLAD_DIR: a checkout of rahulsiripurapu/CLAD-pytorch at 456a56aacadf672b367557640521aa8cbea6677f.
Needs: torch, numpy, python-dateutil, gymnasium[mujoco]==1.2.*, mujoco==3.17.0.
Writes one JSON line per validation: epochs trained, the HERF mean over CLAD's reward slots (one per
skill, `batch_return`), the 25 tasks' returns (each the mean of its slots), the epoch's training task.
"""
import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time
import types

import numpy as np
import torch

PINNED = "456a56aacadf672b367557640521aa8cbea6677f"
# git blob hashes of CLAD's files this run imports, at PINNED.
BLOBS = {
    "algos/diayn_herf.py": "58fc5ae98c948d9a64606e42e30215a129730f5c",
    "algos/sac.py": "2437f796486a4680361141aecbf255d7385d11c9",
    "policies/gmm_policy.py": "53f50700351f664a3a319259d85cb94e5dc0ae57",
    "reward_functions/herf_hc.py": "68fbb63a8f2da598e312c3fa6ccb862fbc54a35c",
    "envs/option_wrapper.py": "987cf6258e52427cc7811d9984bcd52304078a0a",
    "utils/mlp.py": "2cd7ea58a210295b9f0dc959af679a33160cbb44",
    "value_functions/value_function.py": "a15269381b099e927b3fe689f9feede01d75f314",
    "replay_buffers/simple_replay_buffer.py": "4cfeca8457c66e4b319fd515ec7dfc039e45d506",
    "utils/sampler.py": "5664687ad80643e4f970689a57160875a98e3f4c",
}


def check_checkout(clad_dir):
    for path, blob in BLOBS.items():
        found = subprocess.run(["git", "hash-object", os.path.join(clad_dir, path)],
                               capture_output=True, text=True, check=True).stdout.strip()
        if found != blob:
            sys.exit(f"{clad_dir}/{path} is not CLAD-pytorch's file at {PINNED} (blob {found}, want {blob})")


def stub_unavailable_modules():
    """Modules CLAD imports but this run never uses: pytorch-lightning is only DHERF's base class (the loop
    is `fit` below), cv2 only renders (render_validation: false), gym only for the Box OptionWrapper imports."""
    pl = types.ModuleType("pytorch_lightning")
    pl.LightningModule = torch.nn.Module
    cv2 = types.ModuleType("cv2")
    gym = types.ModuleType("gym")
    gym.spaces = types.ModuleType("gym.spaces")
    gym.spaces.Box = object
    sys.modules.update({"pytorch_lightning": pl, "cv2": cv2, "gym": gym, "gym.spaces": gym.spaces})


class HalfCheetahV5:
    """rllab's GymEnv interface (what CLAD's OptionWrapper wraps) over Gymnasium's HalfCheetah-v5."""

    def __init__(self, seed):
        import gymnasium
        import spaces  # CLAD's
        self._env = gymnasium.make("HalfCheetah-v5").unwrapped
        self._env.reset(seed=seed)
        obs_dim = self._env.observation_space.shape[0]
        self.observation_space = spaces.Box(low=np.full(obs_dim, -np.inf), high=np.full(obs_dim, np.inf))
        self.action_space = spaces.Box(low=self._env.action_space.low.astype(np.float64),
                                       high=self._env.action_space.high.astype(np.float64))
        # mujoco-py 0.5's names, read by OptionWrapper.step/m_step for the HERF rewards.
        self.env = types.SimpleNamespace(model=types.SimpleNamespace(data=_QposView(self._env)), dt=self._env.dt)

    def reset(self, state=None):
        assert state is None, "CLAD's HERF never resets to a given state"
        obs, _ = self._env.reset()
        return obs

    def step(self, action):
        obs, reward, terminated, _truncated, info = self._env.step(np.asarray(action, dtype=np.float64))
        return obs, reward, terminated, info


class _QposView:
    def __init__(self, env):
        self._env = env

    @property
    def qpos(self):
        return self._env.data.qpos.copy()


def read_checkpoint(path):
    """This project's checkpoint file, read by its own Python reader (python/clad_checkpoint.py,
    CRC checked): the header and the tensors by name."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python"))
    import clad_checkpoint
    try:
        ckpt = clad_checkpoint.read(path)
    except clad_checkpoint.CheckpointError as e:
        sys.exit(str(e))
    return ckpt.header, ckpt.tensors


def copy_mlp(flat, sequential, in_order=None):
    """Our Mlp's flat parameters (per layer: W column-major out × in, then bias) into an nn.Sequential of
    Linear/ReLU; `in_order[j]` = our input column for CLAD's input j."""
    linears = [m for m in sequential if isinstance(m, torch.nn.Linear)]
    off = 0
    for n, lin in enumerate(linears):
        o, i = lin.weight.shape
        w = flat[off:off + i * o].reshape(i, o).T
        off += i * o
        if n == 0 and in_order is not None:
            w = w[:, in_order]
        lin.weight.data.copy_(torch.from_numpy(np.ascontiguousarray(w)))
        lin.bias.data.copy_(torch.from_numpy(flat[off:off + o].copy()))
        off += o
    assert off == len(flat), f"{len(flat)} parameters, the net takes {off}"


def load_agent(model, t, obs_dim, act_dim, num_skills):
    copy_mlp(t["policy"], model.policy.net)
    q_order = list(range(obs_dim)) + [obs_dim + act_dim + z for z in range(num_skills)] + \
        [obs_dim + j for j in range(act_dim)]
    copy_mlp(t["q0"], model.qf.mlp.net, q_order)
    copy_mlp(t["v"], model.vf.mlp.net)
    copy_mlp(t["v_target"], model.vf_target.mlp.net)


def hparams(args, sac, num_skills):
    """CLAD's configs/config.yaml with configs/mode/herf.yaml over it (half_cheetah), all skills trained
    together (`single_skill: null`, what the thesis's HERF benchmark runs); the network's shape (skills,
    width, K) is the agent's — the thesis's (50, 300, 4) for its agents."""
    from utils.config import Config
    return Config(dict(
        num_skills=num_skills, K=sac["components"], scale_entropy=1.0, tau=0.01, reg=0.001,
        layer_size=sac["hidden"][0],
        deterministic_eval=True, epoch_length=1000, lr=3e-4, batch_size=128, max_path_length=1000,
        discount=0.99, scale_reward=1.0, max_pool_size=1000000, min_pool_size=1000, seed=args.seed,
        save_full_state=True, render_validation=False, n_epochs_eval=args.eval_every, num_runs=2,
        disc_size=[20, 40, 75, 150], single_skill=None, double_skill=None, device="cpu", eps=1e-6,
        add_p_z=True, env="half-cheetah",
    ))


def fit(model, epochs, out, started):
    """pytorch-lightning 0.7.5's Trainer.fit for this module (one process, CPU, no gradient clipping)."""
    optimizers = model.configure_optimizers()
    model.current_epoch = 0
    model.on_sanity_check_start()
    report(out, 0, model, model.validation_epoch_end([]), started)
    for epoch in range(epochs):
        model.current_epoch = epoch
        model.on_epoch_start()
        task = int(model.env.reward_fn.skill)
        for batch_idx in range(model.hparams.epoch_length):
            b = model.pool.random_batch(model.hparams.batch_size)
            batch = [torch.from_numpy(b[k]) for k in ("observations", "actions", "rewards")] + \
                [torch.from_numpy(b["dones"]).float(), torch.from_numpy(b["next_observations"])]
            for idx, opt in enumerate(optimizers):
                model.training_step(batch, batch_idx, idx)["loss"].backward()
                opt.step()
                opt.zero_grad()
            model.on_batch_end()
        logs = model.validation_epoch_end([])
        if epoch % model.hparams.n_epochs_eval == 0:
            report(out, epoch + 1, model, logs, started, task)


def report(out, epochs_trained, model, logs, started, task=None):
    # batch_eval returns every slot's return and DHERF logs their mean; slot i holds task i mod 25.
    returns = model.last_batch_returns
    tasks = [float(np.mean(returns[i::25])) for i in range(25)]
    row = {"epoch": epochs_trained, "herf": float(np.mean(returns)), "tasks": tasks,
           "train_task": task, "val_return": float(logs["log"]["path_return"]),
           "seconds": round(time.time() - started, 1)}
    assert abs(row["herf"] - float(logs["log"]["batch_return"])) < 1e-6 * max(1.0, abs(row["herf"]))
    out.write(json.dumps(row) + "\n")
    out.flush()
    print(f"epoch {epochs_trained}: HERF {row['herf']:.1f} ({row['seconds']} s)", flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("clad_dir")
    p.add_argument("checkpoint")
    p.add_argument("out")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--seed", type=int, default=1, help="CLAD's config.yaml seed (default 1; 0 is refused)")
    p.add_argument("--eval-every", type=int, default=1, help="n_epochs_eval (CLAD: 50)")
    args = p.parse_args()
    if args.seed == 0:
        sys.exit("--seed 0 makes CLAD's Config.set_seed draw a seed from /dev/urandom; use 1 or more")
    if os.path.exists(args.out):
        sys.exit(f"{args.out} exists; remove it to run this peer again")
    clad_dir = os.path.abspath(args.clad_dir)
    check_checkout(clad_dir)
    torch.set_num_threads(1)
    sys.path.insert(0, clad_dir)
    stub_unavailable_modules()

    import envs.option_wrapper as option_wrapper
    selector = types.ModuleType("envs.env_selector")

    def env_selector(config, seed=None):  # CLAD's envs/env_selector.py for half-cheetah, on Gymnasium
        return option_wrapper.optionwrap(HalfCheetahV5(config.seed if seed is None else seed), config.num_skills)
    selector.env_selector = env_selector
    sys.modules["envs.env_selector"] = selector

    from utils.config import Config
    from algos.diayn_herf import DHERF

    header, tensors = read_checkpoint(args.checkpoint)
    sac = header["config"]["sac"]
    num_skills = header["config"]["diayn"]["num_skills"]
    if sac["form"] != "v1" or num_skills % 25 != 0 or len(set(sac["hidden"])) != 1:
        sys.exit(f"{args.checkpoint}: CLAD's HERF needs a SAC-v1 agent with 25 or 50 skills and equal hidden widths")
    con = hparams(args, sac, num_skills)
    Config.set_seed(con.seed)  # main.py: Config.set_seed(con.seed), before the module is built
    model = DHERF(con)
    obs_dim = model.Do - con.num_skills
    load_agent(model, tensors, obs_dim, model.Da, con.num_skills)

    batch_eval = model.batch_eval

    def recorded_batch_eval():
        model.last_batch_returns = batch_eval()
        return model.last_batch_returns
    model.batch_eval = recorded_batch_eval

    started = time.time()
    with open(args.out, "w") as out:
        fit(model, args.epochs, out, started)


if __name__ == "__main__":
    main()
