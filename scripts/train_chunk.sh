#!/usr/bin/env bash
# One chunk of a long training run on a time-limited machine: train (or resume) for MINUTES of wall-clock time,
# then pack the run directory's config, TensorBoard events and latest checkpoint into OUTDIR/TASK_RUN_NAME.tgz to
# carry to the next chunk (unpack into logs/, or keep it in the repository with scripts/keep_run.sh; then run this
# again: it resumes).
#   bash scripts/train_chunk.sh TASK RUN_NAME MINUTES OUTDIR [train.py options ...]
# FORK_FROM=RUN_DIR starts a run that has no checkpoint yet from another run's latest one (a variant that goes on
# from where that run stopped, in its own directory).
# Several chunks may run side by side on one card (each packs its own file).
set -euo pipefail
task="$1" name="$2" minutes="$3" out="$4"
shift 4
run="logs/$task/$name"
resume=()
# a run kept in the repository (scripts/keep_run.sh) seeds a fresh machine's or clone's empty logs/
if ! compgen -G "$run/model_*.pt" > /dev/null && compgen -G "checkpoints/$task/$name/model_*.pt" > /dev/null; then
    mkdir -p "$run" && cp "checkpoints/$task/$name"/* "$run/"
    echo "resuming the kept run checkpoints/$task/$name"
fi
if compgen -G "$run/model_*.pt" > /dev/null; then
    resume=(--resume "$run")
elif [ -n "${FORK_FROM:-}" ]; then
    resume=(--resume "$FORK_FROM") && echo "starting $run from $FORK_FROM"
fi
mkdir -p "$out"
# rsl-rl prints its model layout and a git notice at start: keep the log to the training lines.
# A failed train.py (a NaN check, a CUDA error, a kill) still packs what it saved before: the last call's
# checkpoints would not come back otherwise. The chunk's exit status stays train.py's.
rc=0
python train.py --task "$task" --run-name "$name" --time-limit "$minutes" --save-interval 200 "${resume[@]}" "$@" 2>&1 \
    | grep -v -E "^\s+\(|^\s+\)|^Could not find git|MLPModel|Sequential|Linear|ELU|EmpiricalNormalization|Gaussian|^\)" \
    | tee -a "$out/train_$name.log" || rc=${PIPESTATUS[0]}
if ! compgen -G "$run/model_*.pt" > /dev/null; then
    echo "train_chunk.sh: $run has no checkpoint to pack (train.py exited $rc)" >&2
    exit $((rc ? rc : 1))
fi
latest=$(ls "$run"/model_*.pt | sort -V | tail -1)  # by iteration: model_1000 after model_883
tar czf "$out/${task}_$name.tgz" -C logs "$task/$name/config.json" $(cd logs && ls "$task/$name"/events.out.tfevents.*) \
    "${latest#logs/}"
echo "packed $latest into $out/${task}_$name.tgz ($(du -h "$out/${task}_$name.tgz" | cut -f1))"
exit "$rc"
