#!/usr/bin/env bash
# The CGCL r ablation's training on one machine, one arm after another: every fixed r and the full curriculum, from
# scratch on the recipe of scripts/climb_scratch.sh, the same seed, worlds and iteration budget.
#   bash scripts/rsweep_train.sh ITERATIONS [train.py options ...]
# (GPU chunks run the arms two at a time through scripts/gpu_session.sh instead: docs/training.md, "GPU chunk 12".
# Its CGCL arm is the waist ablation's waist arm, checkpoints/climb/scratch_waist, at 1710 iterations: in git at
# 6c790a8, since the kept run went on to 2710.)
set -euo pipefail
iters="$1"; shift
. scripts/climb_scratch.sh
for r in 0.30 0.28 0.26 0.24 0.22; do
    # shellcheck disable=SC2086  # the --set items are words
    python train.py --task climb --num-envs 2048 --run-name "r$r" --seed 0 --max-iterations "$iters" "$@" \
        --set $CLIMB_SCRATCH_SET "train.iteration_budget=$iters" "env.fixed_radius=$r"
done
# shellcheck disable=SC2086
python train.py --task climb --num-envs 2048 --run-name cgcl --seed 0 --max-iterations "$iters" "$@" \
    --set $CLIMB_SCRATCH_SET "train.iteration_budget=$iters"
