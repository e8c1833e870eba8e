#!/usr/bin/env bash
# Warp's kernel cache, carried from one fresh GPU machine to the next. A fresh machine compiles Newton's,
# MuJoCo-Warp's and the project's kernels for CUDA on first use: on an H100 that took over 7 minutes of a 30-minute
# lease (2026-12-14). The cache is keyed by kernel source, options and GPU architecture, so the binaries of one
# Hopper card (H100, H200: sm_90) serve the next; a stale or foreign entry is just recompiled. scripts/warp_aot.py
# builds such a cache without a GPU: WARP_CACHE_PATH=DIR bash scripts/warp_cache.sh pack OUTDIR packs it.
#   bash scripts/warp_cache.sh pack OUTDIR      # on the GPU machine after a run: OUTDIR/warp_cache.tgz.NN, 15 MB parts
#   bash scripts/warp_cache.sh collect DIR      # on the GPU machine, per call: stash the parts (warp_cache*.tgz.NN) in DIR
#   bash scripts/warp_cache.sh unpack           # once all parts are stashed: restore the cache
set -euo pipefail
cache="${WARP_CACHE_PATH:-$HOME/.cache/warp}"  # Warp's default place (it honours the same variable)
stash=/tmp/warp_cache_parts
case "${1:-}" in
pack)
    out="${2:?pack needs OUTDIR}"
    if compgen -G "$cache/wp_*" > /dev/null; then  # Warp reads modules from $cache/VERSION/ only
        echo "warp_cache.sh: $cache holds modules at its top; point WARP_CACHE_PATH at the folder above its" \
            "version folder (e.g. 1.19.0/)" >&2
        exit 1
    fi
    mkdir -p "$out"
    tar czf - -C "$cache" . | split -b 15M -d -a 2 - "$out/warp_cache.tgz."
    du -ch "$out"/warp_cache.tgz.* | tail -1 ;;
collect)
    mkdir -p "$stash"
    cp "${2:?collect needs DIR}"/warp_cache*.tgz.* "$stash/" 2>/dev/null || true
    echo "warp cache: $(ls "$stash" | wc -l) parts stashed" ;;
unpack)  # every archive stashed (warp_cache.tgz.NN, warp_cache_gpu.tgz.NN, ...: parts of one archive share a name)
    mkdir -p "$cache"
    if compgen -G "$stash/warp_cache*.tgz.*" > /dev/null; then
        for archive in $(ls "$stash" | sed 's/\.[0-9]*$//' | sort -u); do
            cat "$stash/$archive".* | tar xzf - -C "$cache"
        done
        echo "warp cache: restored $(find "$cache" -name '*.meta' | wc -l) modules into $cache"
        if compgen -G "$cache/wp_*" > /dev/null; then  # the forty-fifth session's reward part: compiled again
            echo "warp cache: warning: a part holds modules outside a Warp version folder; they will not load" >&2
        fi
    else
        echo "warp cache: no parts stashed; kernels compile on first use"
    fi ;;
*)
    echo "usage: warp_cache.sh pack OUTDIR | collect DIR | unpack" >&2; exit 2 ;;
esac
