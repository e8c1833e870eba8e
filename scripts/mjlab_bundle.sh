#!/usr/bin/env bash
# mjlab's Go1 flat task beside ours on the GPU (issue 6; docs/performance.md, "mjlab"), prepared here:
#   bash scripts/mjlab_bundle.sh
# 1. its wheels for the GPU host's Python 3.12 into .mjlab_whl/ (git-ignored);
# 2. its 42 kernel modules compiled ahead of time for sm_90 (scripts/warp_aot.py --mjlab, about 6 minutes on 2 CPU
#    cores), packed beside them as .mjlab_whl/warp_cache_mjlab.tgz.NN.
# 47 MiB in all: carry .mjlab_whl in a call of its own (not with a bundle chunk); scripts/gpu_session.sh installs
# the wheels into /tmp/site_mjlab, where gpu_measurements.sh finds it, and restores the kernels.
# mjlab pins mujoco / mujoco-warp 3.11 and rsl-rl 5.4.2 against newton's 3.17 and 5.5.1, so it lives in its own
# prefix (here /tmp/site_mjlab_local for this machine's Python, with scipy, which its terrain module imports).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
reqs=(mjlab==1.6.0 mujoco==3.11.0 mujoco-warp==3.11.0 rsl-rl-lib==5.4.2 tyro docstring-parser typeguard prettytable
      wcwidth glfw absl-py cloudpickle ml_dtypes)
grep -qx '/.mjlab_whl/' .git/info/exclude 2>/dev/null || echo '/.mjlab_whl/' >> .git/info/exclude
rm -rf .mjlab_whl && mkdir -p .mjlab_whl
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
    --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .mjlab_whl "${reqs[@]}" 2>&1 | grep -v 'is ignored' || true
[ "$(ls .mjlab_whl/*.whl | wc -l)" -eq ${#reqs[@]} ] || { echo "mjlab_bundle.sh: pip found $(ls .mjlab_whl | wc -l) of ${#reqs[@]} wheels" >&2; exit 1; }
local_prefix=/tmp/site_mjlab_local
python3 -m pip install -q --upgrade --no-deps --target "$local_prefix" "${reqs[@]}" scipy 2>&1 | grep -v 'is ignored' || true
site=$(python3 -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")  # where newton, warp, torch are here
cache=$(mktemp -d) pack=$(mktemp -d); trap 'rm -rf "$cache" "$pack"' EXIT
WARP_CACHE_PATH="$cache" python3 scripts/warp_aot.py --out "$cache" --mjlab "$local_prefix" --mjlab-deps "$site"
WARP_CACHE_PATH="$cache" bash scripts/warp_cache.sh pack "$pack"  # outside the cache it packs
for f in "$pack"/warp_cache.tgz.*; do mv "$f" ".mjlab_whl/warp_cache_mjlab.tgz.${f##*.}"; done
du -sh .mjlab_whl
