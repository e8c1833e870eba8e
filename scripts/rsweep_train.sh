#!/usr/bin/env bash
# The CGCL r ablation's training: every fixed r and the full curriculum, same seed, same iteration budget.
#   bash scripts/rsweep_train.sh ITERATIONS [train.py options ...]
set -euo pipefail
iters="$1"; shift
for r in 0.30 0.28 0.26 0.24 0.22; do
    python train.py --task climb --fixed-r "$r" --run-name "r$r" --max-iterations "$iters" --seed 0 "$@"
done
python train.py --task climb --run-name cgcl --max-iterations "$iters" --seed 0 "$@"
