#!/usr/bin/env bash
# Everything a fresh machine needs beyond the Rust toolchain, Python 3 and pip: MuJoCo's C library
# (scripts/setup-mujoco.sh) and the PyPI `mcap` package that a test reads MCAP logs with.
# Idempotent; no network once both are in place.
set -euo pipefail
here=$(dirname "$0")
bash "$here/setup-mujoco.sh"
python3 -c "import mcap" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check mcap==1.6.0
