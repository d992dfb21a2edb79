#!/usr/bin/env bash
# Fetches MuJoCo 3.17.0's C library from PyPI's `mujoco==3.17.0` wheel into third_party/ (git-ignored)
# and adds the `libmujoco.so` link that mujoco-rs's build.rs looks for via MUJOCO_DYNAMIC_LINK_DIR
# (set in .cargo/config.toml). Binaries find the library at run time through an rpath that
# tools/mujoco_rpath.rs adds at link time. Idempotent: after the first run it touches no network.
set -euo pipefail

version=3.17.0
root=$(cd "$(dirname "$0")/.." && pwd)
dest="$root/third_party/mujoco-$version"
lib="$dest/lib/libmujoco.so.$version"

if [[ -f "$lib" && -L "$dest/lib/libmujoco.so" && -f "$dest/include/mujoco/mujoco.h" ]]; then
  exit 0
fi

case "$(uname -m)" in
  x86_64) platform=manylinux_2_28_x86_64 ;;
  aarch64) platform=manylinux_2_28_aarch64 ;;
  *) echo "error: setup-mujoco: no MuJoCo wheel for machine type $(uname -m)" >&2; exit 1 ;;
esac

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "setup-mujoco: downloading mujoco==$version ($platform) from PyPI" >&2
# Any CPython wheel carries the same libmujoco; pin one so the download does not depend on the local Python.
python3 -m pip download --quiet --no-deps --only-binary=:all: --platform "$platform" \
  --python-version 3.11 --implementation cp "mujoco==$version" -d "$tmp"
wheel=$(ls "$tmp"/mujoco-"$version"-*.whl)

# Unpack into a temp folder, then rename, so an interrupted run never leaves a half-made install.
python3 - "$wheel" "$tmp/unpacked" "$version" <<'PY'
import sys, zipfile, os, shutil
wheel, out, version = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist()
             if n == f"mujoco/libmujoco.so.{version}" or n.startswith("mujoco/include/")
             or n.startswith(f"mujoco-{version}.dist-info/licenses/")]
    z.extractall(out, names)
os.makedirs(f"{out}/lib")
shutil.move(f"{out}/mujoco/libmujoco.so.{version}", f"{out}/lib/")
shutil.move(f"{out}/mujoco/include", f"{out}/include")
shutil.move(f"{out}/mujoco-{version}.dist-info/licenses", f"{out}/licenses")
PY
ln -s "libmujoco.so.$version" "$tmp/unpacked/lib/libmujoco.so"
rm -rf "$tmp/unpacked/mujoco" "$tmp/unpacked/mujoco-$version.dist-info"
mkdir -p "$root/third_party"
rm -rf "$dest"
mv "$tmp/unpacked" "$dest"
echo "setup-mujoco: installed $dest" >&2
