#!/usr/bin/env bash
# The GPU measurements behind docs/performance.md and docs/terrain.md, in one command:
#   bash scripts/gpu_measurements.sh OUTDIR [STEP ...]     (OUTDIR defaults to $OUT, else ./measurements)
# STEPs (default: stand env train, the table of docs/performance.md: 1024-16384 worlds, both tasks, and mjlab's Go1
# flat task beside them when it is installed in its own prefix $MJLAB_PREFIX, default /tmp/site_mjlab; $MJLAB_DEPS,
# default /tmp/site, is the main prefix whose other packages it may use). Also: terrain (flat vs the chimney's
# meshes and boxes), boxes (flat vs per-world boxes only), boxes_env (the climbing env and PPO on smooth and tiled
# boxes), boxes_tiles (6 slabs, tiled walls), tangent (the default boxes, 4 slabs on tangents with 1 m tiles, beside
# 5 and 6 slabs, and the climbing env on them), defaults (the climbing env as trained, at 16384 worlds; PPO at
# 4096), variants (the env step on the meshes at 4096 worlds under settings the profile said may pay: contact gap,
# solver iterations; the default boxes at 16384) and mjlab (only the walking task beside mjlab). Each writes a JSON
# file and appends its table to OUTDIR/measurements.log; a failing step does not stop the others. On machines that
# may be taken back mid-run, run the steps as separate commands.
set -u
out="${1:-${OUT:-measurements}}"
shift || true
steps="${*:-stand env train}"
mkdir -p "$out"
export PYTHONUNBUFFERED=1
b="python -m kleiyn_newton.bench --steps 100 --repeats 3 --warmup 10"
# shorter runs for the env-step variants (the climbing step on meshes takes ~70 ms at 4096 worlds, and each row
# times it three ways)
v="python -m kleiyn_newton.bench --steps 30 --repeats 2 --warmup 5"
run() { echo "== $*" | tee -a "$out/measurements.log"; "$@" 2>&1 | tee -a "$out/measurements.log"; }
# mjlab's Go1 flat task beside ours in the env and train steps, when it is installed in its own prefix
mjlab_prefix="${MJLAB_PREFIX:-/tmp/site_mjlab}"
m=""
if [ -d "$mjlab_prefix/mjlab" ]; then m="--mjlab $mjlab_prefix --mjlab-deps ${MJLAB_DEPS:-/tmp/site}"; fi
for step in $steps; do
    case "$step" in
    stand)  # raw physics of the standing robot on flat ground: the baseline of every other number (rerun per card)
        run $b --worlds 1024 4096 8192 16384 --json "$out/stand.json" ;;
    terrain)  # flat ground vs the CGCL grid as meshes (Newton's pipeline): 100 meshes, or merged into one
        run $b --worlds 4096 --terrain flat climb_grid climb_grid_merged walk_grid --sim use_mujoco_contacts=false \
            --json "$out/terrain_newton.json"
        # the smooth cells as per-world boxes with MuJoCo's own collision (each world holds only its own cell)
        run $b --worlds 4096 --terrain flat climb_boxes --json "$out/terrain_boxes_per_world.json"
        # the broad phase: Newton's default tests every robot shape against all 100 terrain meshes (explicit pairs)
        run $b --worlds 4096 --terrain climb_grid --sim use_mujoco_contacts=false broad_phase=sap \
            --json "$out/terrain_newton_sap.json" ;;
    boxes)  # issue 3's comparison for the per-world boxes alone: flat ground vs the level-0 cells as boxes
        # (terrain.BOX_ARC_SEGMENTS slabs per arc, whole walls, and 12), one run
        run $b --worlds 4096 --terrain flat climb_boxes climb_boxes:12 --json "$out/stand_boxes.json" ;;
    boxes_tiles)  # 6 slabs per arc with the wall faces whole, in 1 m tiles (36 boxes per world) and in 0.5 m tiles
        # (96), against flat ground in one run; then the climbing env on 6 slabs, with its profile
        run $b --worlds 4096 --terrain flat climb_boxes:6 climb_boxes:6:1.0 climb_boxes:6:0.5 \
            --json "$out/stand_boxes_tiles.json"
        run $v --scenario env --task climb --worlds 4096 --env terrain_boxes=true terrain_box_arc_segments=6 \
            --profile 3 --json "$out/env_boxes_arc6.json" ;;
    tangent)  # the slabs on tangents of the arc (terrain.arc_slab_faces): 4 with 1 m tiles (the default), 5 with 1 m
        # tiles, 6 with 0.5 m tiles, against flat ground in one run; then the climbing env step on the default boxes
        run $b --worlds 4096 --terrain flat climb_boxes:4:1.0 climb_boxes:5:1.0 climb_boxes:6:0.5 \
            --json "$out/stand_boxes_tangent.json"
        run $v --scenario env --task climb --worlds 4096 --json "$out/env_boxes_tangent.json" ;;
    boxes_env)  # whether the boxes can become the climbing terrain: the env step on smooth and tiled (rough) boxes
        # at 4096 worlds, and PPO on the tiled ones (what training would run on); the rows of docs/performance.md
        # (measured with evenly spaced chords, before cell_boxes spaced them closer near the floor)
        e="--env terrain_boxes=true"
        run $v --scenario env --task climb --worlds 4096 $e terrain_box_tile=0 terrain_box_arc_segments=12 \
            --json "$out/env_boxes.json"
        run $v --scenario env --task climb --worlds 4096 $e terrain_box_tile=0.5 terrain_box_arc_segments=12 \
            --json "$out/env_boxes_tiled.json"
        run $v --scenario env --task climb --worlds 4096 $e terrain_box_tile=0.5 terrain_box_arc_segments=6 \
            --json "$out/env_boxes_tiled_arc6.json"
        run python -m kleiyn_newton.bench --scenario train --task climb --worlds 4096 --iterations 5 \
            $e terrain_box_tile=0.5 terrain_box_arc_segments=12 --json "$out/train_boxes_tiled.json"
        # moving robots among boxes make more contacts than standing ones: what half the solver's iteration cap gains
        run $v --scenario env --task climb --worlds 4096 $e terrain_box_tile=0 terrain_box_arc_segments=12 \
            --sim iterations=10 --json "$out/env_boxes_iter10.json" ;;
    env)  # the full environment step next to raw physics of the same scene (and mjlab's Go1 task, if installed);
        # then where the time goes at 4096 worlds (eager steps, kernel by kernel)
        # shellcheck disable=SC2086  # $m: words
        run $b --scenario env --task climb walk --worlds 1024 4096 8192 16384 $m --json "$out/env.json"
        run $v --scenario env --task climb walk --worlds 4096 --profile 5 --json "$out/env_profile.json" ;;
    train)  # PPO iterations of train.py (and of mjlab's runner on its Go1 task, if installed)
        # shellcheck disable=SC2086
        run python -m kleiyn_newton.bench --scenario train --task climb walk --worlds 4096 --iterations 5 $m \
            --json "$out/train.json" ;;
    variants)  # candidates for the meshes' two large costs (docs/performance.md, "Where the time goes"; the climbing
        # env on meshes, as it was then)
        run $v --scenario env --task climb walk --worlds 4096 --env terrain_boxes=false --json "$out/env_gap5mm.json"
        run $v --scenario env --task climb walk --worlds 4096 --env terrain_boxes=false --sim iterations=10 \
            --json "$out/env_iter10.json"
        run $v --scenario env --task climb --worlds 4096 --env terrain_boxes=false --sim contact_gap=0.02 \
            --json "$out/env_gap2cm.json"
        # the climbing env's default boxes at 16384 worlds
        run $v --scenario env --task climb --worlds 16384 --json "$out/env_boxes_16384.json" ;;
    defaults)  # the climbing env as trained now (4 tangent slabs with 1 m tiles, the solver cap of 10) at 16384
        # worlds, and PPO on it at 4096
        run $v --scenario env --task climb --worlds 16384 --json "$out/env_climb_16384.json"
        run python -m kleiyn_newton.bench --scenario train --task climb --worlds 4096 --iterations 5 \
            --json "$out/train_climb.json" ;;
    mjlab)  # our walking env step and training next to mjlab's Go1 flat velocity task, same world counts
        m="--mjlab $mjlab_prefix --mjlab-deps ${MJLAB_DEPS:-/tmp/site}"
        run $b --scenario env --task walk --worlds 4096 16384 $m --json "$out/mjlab_env.json"
        run python -m kleiyn_newton.bench --scenario train --task walk --worlds 4096 --iterations 5 $m \
            --json "$out/mjlab_train.json" ;;
    *) echo "unknown step $step (stand, terrain, boxes, boxes_tiles, tangent, boxes_env, env, train, variants, defaults, mjlab)" >&2
       exit 2 ;;
    esac
done
