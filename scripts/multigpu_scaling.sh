#!/usr/bin/env bash
# Issue 9 on a machine with several GPUs of one host: the climbing task trained with K = 1, 2 (4) torchrun processes,
# one after another, the same worlds per GPU and the same minutes each, then analysis.scaling's table and curve:
#   bash scripts/multigpu_scaling.sh OUTDIR MINUTES K [K ...]        e.g. bash scripts/multigpu_scaling.sh $OUT 4 1 2
# Writes into OUTDIR (the GPU tool's limit is 8 files): scaling.log, scaling/scaling.{png,json} and climb_kK.tgz per K
# (LOGDIR/climb/kK, for scripts/keep_run.sh). Environment:
#   WORLDS        worlds per GPU (default 4096)
#   SCALING_FORK  a run directory every K starts from (e.g. checkpoints/climb/scratch_waist, whose success rate moves
#                 within minutes where a run from scratch stays at 0 for longer than a call lasts); default: scratch
#   SCALING_SET   train.py --set items (default: scripts/climb_scratch.sh's recipe from scratch, none for a fork,
#                 which keeps its own config; a fork's iteration budget is lifted either way)
#   ITERATIONS    an iteration cap besides MINUTES (default: none); DEVICE: cpu runs it on CPU processes (tests)
#   LOGDIR        root of the run directories (default: logs); a run kK already there is refused, not written into
# NCCL's NVLink multicast stays off (NCCL_NVLS_ENABLE=0), as the GPU machines require.
set -euo pipefail
out="${1:?usage: multigpu_scaling.sh OUTDIR MINUTES K [K ...]}" minutes="${2:?MINUTES}"
shift 2
[ $# -ge 1 ] || { echo "multigpu_scaling.sh: name at least one K (processes), e.g. 1 2" >&2; exit 2; }
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
logdir="${LOGDIR:-logs}"
for k in "$@"; do
    if [ -e "$logdir/climb/k$k" ]; then
        echo "multigpu_scaling.sh: $logdir/climb/k$k exists: move it away or set LOGDIR" >&2
        exit 1
    fi
done
. "$repo/scripts/climb_scratch.sh"
fork=()
if [ -n "${SCALING_FORK:-}" ]; then
    fork=(--resume "$SCALING_FORK")
    set_items="${SCALING_SET:-}"
else
    set_items="${SCALING_SET-$CLIMB_SCRATCH_SET}"
fi
device=()
[ -n "${DEVICE:-}" ] && device=(--device "$DEVICE")
export NCCL_NVLS_ENABLE=0 PYTHONUNBUFFERED=1
mkdir -p "$out"
exec > >(tee -a "$out/scaling.log") 2>&1
nvidia-smi --query-gpu=index,name,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi"
runs=()
for k in "$@"; do
    echo "== K = $k: $(date -u +%H:%M:%S)"
    # shellcheck disable=SC2086  # the --set items are words
    python -m torch.distributed.run --standalone --nproc_per_node="$k" "$repo/train.py" --task climb \
        --num-envs "${WORLDS:-4096}" --logdir "$logdir" --run-name "k$k" --time-limit "$minutes" \
        --max-iterations "${ITERATIONS:-1000000}" --save-interval 1000000 "${fork[@]}" "${device[@]}" \
        --set $set_items train.iteration_budget=None
    runs+=("$logdir/climb/k$k")
    tar -czf "$out/climb_k$k.tgz" -C "$logdir" "climb/k$k"
done
python -m kleiyn_newton.analysis.scaling "${runs[@]}" --out "$out/scaling"
