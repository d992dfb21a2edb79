"""Read this project's checkpoints and metrics from Python (numpy only).

A checkpoint (common/src/checkpoint.rs) is `CLADCKPT`, a format version (u32), a header length
(u64), a JSON header (config, env spec, counters, ...; "tensors" lists each tensor's name and
length), the tensors' float32 values, and (format 2) the CRC-32 of everything before it. The
config's input paths (`retrain.discriminator`, `finetune.policy`, ...) are relative to the
checkpoint's directory, as the run directory's config.toml records them.

    import clad_checkpoint as cc
    ckpt = cc.read("runs/quickstart/seed0/diayn/checkpoint.ckpt")
    policy = cc.Policy.of(ckpt)
    action = policy.act(obs, skill=3)        # tanh of the heaviest component's mean
    disc = cc.Discriminator.of(ckpt)         # or of cc.read(".../distill/student_w20.ckpt")
    log_q = disc.log_probs(obs)              # log q(z|s) for every skill z
    rows = cc.read_metrics("runs/quickstart/seed0/diayn")

Networks are MLPs with ReLU hidden layers and a linear output; a policy's input is the observation
followed by a one-hot skill (none in mode "sac"); Q's is the observation, the action, then the skill.
The policy's output per component k is [log w_k, mu_k (A values), log sigma_k (A values)].
"""

import json
import struct
import zlib
from pathlib import Path

import numpy as np

MAGIC = b"CLADCKPT"
# The envs' sizes (common/src/sim/env.rs): actions per kind, observations per kind and layout.
ACT_DIM = {"half_cheetah": 6, "ant": 8, "hopper": 3}
OBS_DIM = {("half_cheetah", "v5"): 17, ("ant", "v5"): 105, ("ant", "ant_v1"): 111, ("hopper", "v5"): 11}
PREFIX = 8 + 4 + 8


class CheckpointError(Exception):
    pass


class Checkpoint:
    """A checkpoint's header (a dict) and tensors (name -> float32 array)."""

    def __init__(self, header, tensors):
        self.header = header
        self.tensors = tensors

    @property
    def config(self):
        return self.header.get("config", {})

    def __getitem__(self, name):
        return self.tensors[name]


def read(path):
    """The checkpoint at `path`; a foreign, truncated or damaged file raises CheckpointError."""
    raw = Path(path).read_bytes()
    if raw[:8] != MAGIC:
        raise CheckpointError(f"{path}: not a checkpoint (no CLADCKPT header)")
    if len(raw) < PREFIX:
        raise CheckpointError(f"{path}: truncated or corrupt: {len(raw)} bytes")
    (version,) = struct.unpack("<I", raw[8:12])
    if version == 2:
        body, (stored,) = raw[:-4], struct.unpack("<I", raw[-4:])
        if zlib.crc32(body) != stored:
            raise CheckpointError(f"{path}: truncated or corrupt: checksum mismatch")
    elif version == 1:
        body = raw
    else:
        raise CheckpointError(f"{path}: checkpoint format version {version}, this reader reads 1 and 2")
    (header_len,) = struct.unpack("<Q", body[12:20])
    if PREFIX + header_len > len(body):
        raise CheckpointError(f"{path}: truncated or corrupt: header of {header_len} bytes")
    header = json.loads(body[PREFIX:PREFIX + header_len])
    infos = header.pop("tensors", [])
    off = PREFIX + header_len
    if off + 4 * sum(t["len"] for t in infos) != len(body):
        raise CheckpointError(f"{path}: truncated or corrupt: the tensor list does not match the data")
    tensors = {}
    for t in infos:
        tensors[t["name"]] = np.frombuffer(body, dtype="<f4", count=t["len"], offset=off).copy()
        off += 4 * t["len"]
    return Checkpoint(header, tensors)


def mlp_layers(flat, widths):
    """A flat MLP parameter vector (per layer: W out x in stored column-major, then b) as a list of
    (W, b) with W of shape (out, in); `widths` = [inputs, hidden..., outputs]."""
    layers, off = [], 0
    for i, o in zip(widths[:-1], widths[1:]):
        w = flat[off:off + i * o].reshape(i, o).T
        off += i * o
        layers.append((w, flat[off:off + o]))
        off += o
    if off != len(flat):
        raise CheckpointError(f"{len(flat)} parameters, widths {widths} take {off}")
    return layers


def forward(layers, x):
    """The MLP on one input vector (float32): ReLU between layers, linear output."""
    h = np.asarray(x, dtype=np.float32)
    for n, (w, b) in enumerate(layers):
        h = w @ h + b
        if n + 1 < len(layers):
            h = np.maximum(h, 0.0)
    return h


def obs_dim_of(env):
    """The observation length of a header's env spec."""
    return OBS_DIM[(env["kind"], env.get("obs_layout", "v5"))]


class Policy:
    """The skill-conditioned GMM policy of a learner checkpoint."""

    def __init__(self, layers, obs_dim, act_dim, num_skills, components):
        self.layers, self.obs_dim, self.act_dim = layers, obs_dim, act_dim
        self.num_skills, self.components = num_skills, components

    @classmethod
    def of(cls, ckpt):
        config = ckpt.config
        sac = config.get("sac", {})
        num_skills = config.get("diayn", {}).get("num_skills", 0) if config.get("mode") != "sac" else 0
        components, hidden = sac.get("components", 4), sac.get("hidden", [300, 300])
        act_dim, obs_dim = ACT_DIM[ckpt.header["env"]["kind"]], obs_dim_of(ckpt.header["env"])
        out = components * (2 * act_dim + 1)
        layers = mlp_layers(ckpt["policy"], [obs_dim + num_skills] + hidden + [out])
        return cls(layers, obs_dim, act_dim, num_skills, components)

    def output(self, obs, skill=0):
        x = np.zeros(self.obs_dim + self.num_skills, dtype=np.float32)
        x[:self.obs_dim] = obs
        if self.num_skills:
            x[self.obs_dim + skill] = 1.0
        return forward(self.layers, x)

    def act(self, obs, skill=0):
        """The deterministic action: tanh of the mean of the component with the largest log w
        (log w clipped below at -10, as the head does)."""
        out = self.output(obs, skill)
        stride = 2 * self.act_dim + 1
        log_w = [max(out[k * stride], -10.0) for k in range(self.components)]
        k = int(np.argmax(log_w))
        return np.tanh(out[k * stride + 1:k * stride + 1 + self.act_dim])


class Discriminator:
    """q(z|s): an MLP on the observation with a softmax over skills, from a DIAYN run's learner
    checkpoint (tensor "disc", widths `diayn.disc_hidden`) or a distilled student's file (kind
    "clad-discriminator", its widths and skill count in the header)."""

    def __init__(self, layers, obs_dim, num_skills):
        self.layers, self.obs_dim, self.num_skills = layers, obs_dim, num_skills

    @classmethod
    def of(cls, ckpt):
        if ckpt.header.get("kind") == "clad-discriminator":
            num_skills, hidden = ckpt.header["num_skills"], ckpt.header["hidden"]
        elif ckpt.config.get("mode") == "diayn":
            num_skills, hidden = ckpt.config["diayn"]["num_skills"], ckpt.config["diayn"]["disc_hidden"]
        else:
            raise CheckpointError(f"a {ckpt.config.get('mode')} run's checkpoint has no trained discriminator")
        obs_dim = obs_dim_of(ckpt.header["env"])
        return cls(mlp_layers(ckpt["disc"], [obs_dim] + hidden + [num_skills]), obs_dim, num_skills)

    def log_probs(self, obs):
        """log q(z|s) for every skill z (a log-softmax of the logits)."""
        logits = forward(self.layers, obs)
        top = logits.max()
        return logits - (top + np.log(np.exp(logits - top).sum()))

    def skill(self, obs):
        """The most probable skill."""
        return int(np.argmax(self.log_probs(obs)))


def read_metrics(run_dir):
    """metrics.jsonl of a run directory: one dict per epoch."""
    return [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines() if line.strip()]
