#!/usr/bin/env bash
# One GPU call that does a lease's planned work after the bundle is installed: restore the carried kernel cache,
# name the card, take the measurements given, train the climbing and walking runs side by side for the minutes
# left, and pack everything into at most 8 files under OUTDIR (the GPU tool's limit):
#   bash scripts/gpu_session.sh OUTDIR TRAIN_MINUTES [MEASUREMENT_STEP ...]
# e.g. bash scripts/gpu_session.sh $OUT 6.5 boxes     (steps as in scripts/gpu_measurements.sh; none: train only)
# Runs: logs/climb/$CLIMB_RUN and logs/$SECOND_TASK/$WALK_RUN (SECOND_TASK: walk by default; climb puts a second
# climbing variant beside the first; none: the climbing run alone; CLIMB_RUN=none: the second run alone), resumed when
# their checkpoints came with the call (runs kept under checkpoints/ by scripts/keep_run.sh travel with the tree; or
# unpack the last chunk's .tgz files into logs/ first). Extra train.py options: $CLIMB_SET and $WALK_SET (--set items,
# the latter for the second run); $CLIMB_FORK and $WALK_FORK: a run directory each starts from when it has no
# checkpoint of its own (scripts/train_chunk.sh's FORK_FROM). Files written: measurements.tgz, TASK_RUN.tgz per run,
# train_*.log, session.log and warp_cache_gpu.tgz.NN (the modules this machine compiled). The whole script keeps
# within $SESSION_S seconds (default 540: a GPU call's 600 less the bundle's install): measurements are cut off past
# half of it, and the training minutes shrink to what is left, so that the runs still pack their checkpoints.
# $MEASURE_S moves that cut-off; TRAIN_MINUTES 0 measures only.
set -u
out="${1:?usage: gpu_session.sh OUTDIR TRAIN_MINUTES [STEP ...]}" minutes="${2:?TRAIN_MINUTES}"
shift 2
session_s="${SESSION_S:-540}"
mkdir -p "$out"
exec > >(tee -a "$out/session.log") 2>&1
export PYTHONUNBUFFERED=1
# the kernel caches carried: the project's (.devbundle/wcache) and mjlab's (.mjlab_whl, scripts/mjlab_bundle.sh)
for d in .devbundle/wcache .mjlab_whl; do
    if compgen -G "$d/warp_cache*.tgz.*" > /dev/null; then bash scripts/warp_cache.sh collect "$d"; fi
done
bash scripts/warp_cache.sh unpack
# mjlab's wheels, when carried, into the prefix where gpu_measurements.sh looks for it
if compgen -G ".mjlab_whl/*.whl" > /dev/null && [ ! -d /tmp/site_mjlab/mjlab ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site_mjlab .mjlab_whl/*.whl
fi
touch /tmp/gpu_session.mark
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
python -c "import warp as wp; wp.init(); d = wp.get_device('cuda:0'); \
print('warp loads', d.get_cuda_output_format(), 'for sm', d.get_cuda_compile_arch())" 2>&1 | tail -1
cache="${WARP_CACHE_PATH:-$HOME/.cache/warp}"  # Warp's (and scripts/warp_cache.sh's)
compiled() { find "$cache" -newer /tmp/gpu_session.mark \( -name '*.cubin' -o -name '*.ptx' \) | wc -l; }
pack_new_modules() {  # what this machine compiled (the carried cache lacked it), for the next fresh one: add the
    # parts to .devbundle/wcache/ renamed (warp_cache_gpu_WHAT.tgz.NN): parts of one archive share a name, so a second
    # warp_cache_gpu.tgz.00 there would overwrite the first's
    echo "modules compiled on this machine: $(compiled)"
    local new
    new=$(cd "$cache" && find . -mindepth 2 -maxdepth 2 -type d -newer /tmp/gpu_session.mark)
    if [ -n "$new" ]; then
        # shellcheck disable=SC2086
        (cd "$cache" && tar czf - $new) | split -b 15M -d -a 2 - "$out/warp_cache_gpu.tgz."
    fi
    ls -la "$out"
}
if [ $# -gt 0 ]; then
    limit=$((${MEASURE_S:-$((session_s / 2))} - SECONDS))
    timeout $((limit > 1 ? limit : 1)) bash scripts/gpu_measurements.sh /tmp/gpu_session_m "$@"  # 0: no limit
    tar czf "$out/measurements.tgz" -C /tmp gpu_session_m
    echo "measurements done; modules compiled on this machine so far: $(compiled)"
fi
# 60 s for the iteration past the limit and the packing
minutes=$(python -c "print(round(min($minutes, ($session_s - $SECONDS - 60) / 60), 2))")
if python -c "import sys; sys.exit($minutes > 0)"; then
    echo "no training (TRAIN_MINUTES 0, or no time left)"
    pack_new_modules
    exit 0
fi
echo "training for $minutes minutes"
. scripts/train_base.sh  # $TRAIN_BASE_SET: noise floor, entropy bonus, solver cap, penalty ramp
climb="${CLIMB_RUN:-braced}" walk="${WALK_RUN:-heading}"
# a quarter of the climbing resets braced on the walls (docs/training.md: the policy never reached them on its own)
climb_set="${CLIMB_SET:-env.terrain_boxes=true env.braced_start_share=0.25}"
pids=() logs=()
if [ "$climb" != none ]; then
    # shellcheck disable=SC2086  # the --set items are words
    FORK_FROM="${CLIMB_FORK:-}" bash scripts/train_chunk.sh climb "$climb" "$minutes" "$out" \
        --set $TRAIN_BASE_SET $climb_set > /tmp/gpu_session_climb.log 2>&1 &
    pids+=($!) logs+=(/tmp/gpu_session_climb.log)
fi
if [ "${SECOND_TASK:-walk}" != none ]; then
    # shellcheck disable=SC2086
    FORK_FROM="${WALK_FORK:-}" bash scripts/train_chunk.sh "${SECOND_TASK:-walk}" "$walk" "$minutes" "$out" \
        --set $TRAIN_BASE_SET ${WALK_SET:-} > /tmp/gpu_session_walk.log 2>&1 &
    pids+=($!) logs+=(/tmp/gpu_session_walk.log)
fi
wait "${pids[@]}"  # not a bare wait: that would also wait for the tee of this script's own output
tail -n 3 "${logs[@]}"
pack_new_modules
