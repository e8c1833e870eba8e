#!/usr/bin/env bash
# Keep a GPU chunk's run in the repository, so that the next session (a fresh clone, whose logs/ is empty) can
# resume it: unpack each archive that scripts/train_chunk.sh packed (config.json, TensorBoard events, latest
# checkpoint) into checkpoints/TASK/RUN/, where only the newest model_*.pt stays (git history holds the older ones).
#   bash scripts/keep_run.sh OUT/climb_braced.tgz [...]   then: git add checkpoints && git commit
# scripts/train_chunk.sh resumes from checkpoints/TASK/RUN when logs/TASK/RUN has no checkpoint of its own.
set -euo pipefail
[ $# -gt 0 ] || { echo "usage: keep_run.sh ARCHIVE.tgz [...]" >&2; exit 2; }
for archive in "$@"; do
    [ -f "$archive" ] || { echo "keep_run.sh: no such archive: $archive" >&2; exit 1; }
    tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
    tar xzf "$archive" -C "$tmp" || { echo "keep_run.sh: cannot unpack $archive" >&2; exit 1; }
    cfg=$(cd "$tmp" && ls ./*/*/config.json 2>/dev/null | head -1 || true)
    model=""
    if [ -n "$cfg" ]; then
        run=$(dirname "${cfg#./}")
        model=$(cd "$tmp" && ls "$run"/model_*.pt 2>/dev/null | sort -V | tail -1 || true)
    fi
    [ -n "$model" ] || { echo "keep_run.sh: $archive holds no TASK/RUN/config.json and model_*.pt (not a train_chunk.sh archive)" >&2; exit 1; }
    dest="checkpoints/$run"
    mkdir -p "$dest"
    old=$(ls "$dest"/model_*.pt 2>/dev/null | sort -V | tail -1 || true)
    if [ -n "$old" ] && [ "$(basename "$old" .pt | cut -d_ -f2)" -gt "$(basename "$model" .pt | cut -d_ -f2)" ]; then
        echo "keep_run.sh: $dest already holds $(basename "$old"), newer than $archive's $(basename "$model")" >&2
        exit 1
    fi
    rm -f "$dest"/model_*.pt "$dest"/model_*.onnx  # an exported actor (play.py --export onnx) is its checkpoint's
    cp "$tmp/$cfg" "$tmp/$model" "$dest/"
    cp "$tmp/$run"/events.out.tfevents.* "$dest/" 2>/dev/null || true  # every chunk's: the curves read them together
    rm -rf "$tmp"
    echo "kept $dest: $(basename "$model"), $(ls "$dest"/events.out.tfevents.* | wc -l) event files, $(du -sh "$dest" | cut -f1)"
done
