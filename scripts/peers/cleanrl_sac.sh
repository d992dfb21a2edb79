#!/usr/bin/env bash
# Peer baseline: CleanRL's own sac_continuous_action.py, run outside this repository.
#
# Usage: scripts/peers/cleanrl_sac.sh ENV_ID SEED STEPS OUT.csv
#   e.g. scripts/peers/cleanrl_sac.sh HalfCheetah-v5 0 100000 /tmp/cleanrl_hc_s0.csv
#
# It clones vwxyzjn/cleanrl at a pinned commit into $PEER_DIR (default /tmp/clad-peers), makes a venv
# with torch, Gymnasium 1.2 and mujoco 3.17.0 (our MuJoCo), and adapts only what Gymnasium 1.x changed:
# the vector env autoresets in the same step (infos["final_obs"], infos["final_info"] as a dict of
# arrays). Everything else — networks, losses, hyper-parameters — is CleanRL's file as it is. It runs
# on one thread and writes one line per finished training episode, as it ends:
# step,episodic_return,seconds.
set -euo pipefail
env_id=$1 seed=$2 steps=$3 out=$4
if [ -s "$out" ]; then
    echo "$out exists; remove it to run this peer again" >&2
    exit 1
fi
peer_dir=${PEER_DIR:-/tmp/clad-peers}
commit=fe8d8a03c41a7ef5b523e2e354bd01c363e786bb
mkdir -p "$peer_dir"
if [ ! -d "$peer_dir/cleanrl" ]; then
    # CLEANRL_REPO: another clone of the repository (a machine without GitHub access).
    git clone -q "${CLEANRL_REPO:-https://github.com/vwxyzjn/cleanrl}" "$peer_dir/cleanrl"
fi
git -C "$peer_dir/cleanrl" checkout -q "$commit"
if [ ! -x "$peer_dir/venv/bin/python" ]; then
    python3 -m venv "$peer_dir/venv"
    "$peer_dir/venv/bin/pip" install -q torch "gymnasium[mujoco]==1.2.*" "mujoco==3.17.0" \
        tyro tensorboard stable-baselines3
fi
src="$peer_dir/cleanrl/cleanrl/sac_continuous_action.py"
adapted="$peer_dir/sac_continuous_action_gym1.py"
"$peer_dir/venv/bin/python" - "$src" "$adapted" <<'PY'
import sys
text = open(sys.argv[1]).read()
def swap(old, new):
    global text
    assert text.count(old) == 1, f"CleanRL's file changed: {old!r}"
    text = text.replace(old, new)
# Gymnasium 1.x: same-step autoreset gives the old semantics (final observation in infos).
swap("for i in range(args.num_envs)]\n    )",
     "for i in range(args.num_envs)],\n        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,\n    )")
swap("""        if "final_info" in infos:
            for info in infos["final_info"]:
                if info is not None:
                    print(f"global_step={global_step}, episodic_return={info['episode']['r']}")""",
     """        if "final_info" in infos and "episode" in infos["final_info"]:
            for i in np.nonzero(infos["final_info"]["_episode"])[0]:
                info = {"episode": {k: v[i] for k, v in infos["final_info"]["episode"].items()}}
                if True:
                    print(f"EPISODE,{global_step + 1},{info['episode']['r']},{time.time() - start_time:.1f}", flush=True)""")
swap('infos["final_observation"][idx]', 'infos["final_obs"][idx]')
open(sys.argv[2], "w").write(text)
PY
cd "$peer_dir"
echo "step,episodic_return,seconds" > "$out"
PYTHONPATH="$peer_dir/cleanrl" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 "$peer_dir/venv/bin/python" "$adapted" --env-id "$env_id" \
    --seed "$seed" --total-timesteps "$steps" --no-cuda \
    | grep --line-buffered '^EPISODE,' | stdbuf -oL cut -d, -f2- >> "$out"
