#!/usr/bin/env bash
# Everything a fresh machine needs beyond the Rust toolchain, Python 3 and pip: MuJoCo's C library
# (scripts/setup-mujoco.sh), the PyPI `mcap` and `mcap-protobuf-support` packages that tests decode
# MCAP logs with, PyPI `rliable` for the statistics test, PyPI `tensorboard` for the event-file
# test, and Mesa's EGL for offscreen rendering.
# Idempotent; no network once all are in place.
set -euo pipefail
here=$(dirname "$0")
bash "$here/setup-mujoco.sh"
python3 -c "import mcap, mcap_protobuf" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check mcap==1.6.0 mcap-protobuf-support==0.6.0
# rliable, the reference the statistics test (tests/tests/stats.rs) checks common::stats against;
# arch 7.2 (its bootstrap) does not import with pandas 3.
python3 -c "from rliable import library, metrics" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check rliable==1.2.0 arch==7.2.0 "pandas<3"
# TensorBoard's own reader (EventAccumulator), which tests/tests/tensorboard.rs reads our event
# files with.
python3 -c "from tensorboard.backend.event_processing import event_accumulator" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check tensorboard==2.20.0
# Offscreen rendering (`launcher render`): an EGL driver. Mesa's software one (llvmpipe) runs on
# machines without a GPU; apt needs root (CI runs as root).
if ! ls /usr/lib/*/libEGL.so.1 /usr/lib/*/libEGL_mesa.so.0 /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1; then
  if [[ $(id -u) -eq 0 ]]; then
    echo "setup: installing Mesa's EGL (libegl1 libegl-mesa0 libgl1-mesa-dri) for launcher render" >&2
    (apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null 2>&1 ||
      { apt-get update -qq && apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null; })
  else
    echo "setup: warning: no Mesa EGL and not root: launcher render needs libegl1 libegl-mesa0 libgl1-mesa-dri" >&2
  fi
fi
