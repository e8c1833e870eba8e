#!/usr/bin/env bash
# Issue 9 on a machine with several GPUs of one host: the climbing task trained with K = 1, 2 (4) torchrun processes,
# one after another, the same worlds per GPU and the same minutes each, then analysis.scaling's table and curve:
#   bash scripts/multigpu_scaling.sh OUTDIR MINUTES K [K ...]      e.g. bash scripts/multigpu_scaling.sh $OUT 3.5 1 2
# The Ks' minutes together must fit $SESSION_S seconds (default 540: a GPU call's 600 less start-up and packing).
# Writes into OUTDIR (the GPU tool's limit is 8 files): scaling.log, scaling/scaling.{png,json} and climb_kK.tgz per K
# (LOGDIR/climb/kK, for scripts/keep_run.sh). Environment:
#   WORLDS        worlds per GPU (default 4096; with SCALING_FORK the fork's, so that its levels carry over)
#   SCALING_FORK  a run directory every K starts from (e.g. checkpoints/climb/scratch_waist: the curve from a policy
#                 that climbs); default: from scratch (its success rises within about 600 iterations: GPU chunk 12)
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
export PYTHONPATH="$repo${PYTHONPATH:+:$PYTHONPATH}"  # kleiyn_newton importable from any directory
logdir="${LOGDIR:-logs}"
if ! python -c "import sys; sys.exit(float(sys.argv[1]) * 60 * int(sys.argv[2]) > float(sys.argv[3]))" \
        "$minutes" "$#" "${SESSION_S:-540}"; then
    echo "multigpu_scaling.sh: $# runs of $minutes minutes exceed SESSION_S=${SESSION_S:-540} s" >&2
    exit 2
fi
for k in "$@"; do
    if ! [[ "$k" =~ ^[1-9][0-9]*$ ]]; then
        echo "multigpu_scaling.sh: K must be a positive number of processes, got '$k'" >&2
        exit 2
    fi
    if [ -e "$logdir/climb/k$k" ]; then
        echo "multigpu_scaling.sh: $logdir/climb/k$k exists: move it away or set LOGDIR" >&2
        exit 1
    fi
done
. "$repo/scripts/climb_scratch.sh"
fork=()
worlds="${WORLDS:-4096}"
if [ -n "${SCALING_FORK:-}" ]; then
    fork=(--resume "$SCALING_FORK")
    set_items="${SCALING_SET:-}"
    fork_dir="$SCALING_FORK"
    [ -f "$fork_dir" ] && fork_dir="$(dirname "$fork_dir")"
    if [ -z "${WORLDS:-}" ]; then
        worlds="$(python -c "import json, sys; print(json.load(open(sys.argv[1]))['env']['num_envs'])" \
            "$fork_dir/config.json")"
    fi
else
    set_items="${SCALING_SET-$CLIMB_SCRATCH_SET}"
fi
read -ra set_words <<< "$set_items"  # the --set items, split on white space only (no globbing of their brackets)
device=()
[ -n "${DEVICE:-}" ] && device=(--device "$DEVICE")
export NCCL_NVLS_ENABLE=0 PYTHONUNBUFFERED=1
mkdir -p "$out"
exec > >(tee -a "$out/scaling.log") 2>&1
nvidia-smi --query-gpu=index,name,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi"
runs=()
for k in "$@"; do
    echo "== K = $k: $(date -u +%H:%M:%S)"
    python -m torch.distributed.run --standalone --nproc_per_node="$k" "$repo/train.py" --task climb \
        --num-envs "$worlds" --logdir "$logdir" --run-name "k$k" --time-limit "$minutes" \
        --max-iterations "${ITERATIONS:-1000000}" --save-interval 1000000 "${fork[@]}" "${device[@]}" \
        --set "${set_words[@]}" train.iteration_budget=None
    runs+=("$logdir/climb/k$k")
    tar -czf "$out/climb_k$k.tgz" -C "$logdir" "climb/k$k"
done
python -m kleiyn_newton.analysis.scaling "${runs[@]}" --out "$out/scaling"
exec >&- 2>&-  # let tee write the table into scaling.log before the call's files are collected
wait
