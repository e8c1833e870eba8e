#!/usr/bin/env bash
# The GPU measurements behind docs/performance.md and docs/terrain.md, in one command:
#   bash scripts/gpu_measurements.sh OUTDIR        (OUTDIR defaults to $OUT, else ./measurements)
# Each step writes a JSON file and appends its table to OUTDIR/measurements.log; a failing step does not stop the
# others. Takes about 8 minutes on one H100 with a cold Warp kernel cache.
set -u
out="${1:-${OUT:-measurements}}"
mkdir -p "$out"
export PYTHONUNBUFFERED=1
b="python -m kleiyn_newton.bench --steps 100 --repeats 3 --warmup 10"
run() { echo "== $*" | tee -a "$out/measurements.log"; "$@" 2>&1 | tee -a "$out/measurements.log"; }
# Raw physics of the standing robot on flat ground (the baseline of every other number; rerun on each card).
run $b --worlds 1024 4096 16384 --json "$out/stand.json"
# Terrain representation: flat ground vs the CGCL grid, as meshes (Newton's pipeline) and as boxes (MuJoCo's).
run $b --worlds 4096 --terrain flat climb_grid_boxes --json "$out/terrain_mujoco.json"
run $b --worlds 4096 --terrain flat climb_grid walk_grid --sim use_mujoco_contacts=false --json "$out/terrain_newton.json"
# The full environment step next to raw physics of the same scene.
run $b --scenario env --task climb walk --worlds 4096 16384 --json "$out/env.json"
# PPO iterations of train.py.
run python -m kleiyn_newton.bench --scenario train --task climb walk --worlds 4096 --iterations 5 \
    --json "$out/train.json"
