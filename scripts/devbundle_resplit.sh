#!/usr/bin/env bash
# Re-split the GPU bundle (.devbundle/p00..., made by shared/device/bundle.sh in chunks of 60 MiB) into chunks
# that leave room for the working tree: a call carries at most 64 MiB with the tree, and the tree grows with the
# runs kept under checkpoints/ (scripts/keep_run.sh). Rewrites the chunks and the manifest's count; install.sh is
# unchanged (it installs once all chunks have arrived).
#   bash scripts/devbundle_resplit.sh            chunk size: the largest that leaves 63 MiB for a chunk and the
#                                                tracked tree, and for the last chunk, the tree and the kernel cache
#                                                (.devbundle/wcache, which the last install call carries too)
#   bash scripts/devbundle_resplit.sh 50         chunks of 50 MiB
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
[ -f .devbundle/manifest ] || { echo "devbundle_resplit.sh: no .devbundle/manifest; run bash ../shared/device/bundle.sh first" >&2; exit 1; }
total_mib() { tail -1 | awk '{print int($1 / 1048576) + 1}'; }  # du -cb's total, rounded up to whole MiB
tree_mib=$(git ls-files -z | xargs -0 du -cb | total_mib)
room=$((63 - tree_mib))
last_room=$((room - $(if [ -d .devbundle/wcache ]; then du -cb .devbundle/wcache | total_mib; else echo 0; fi)))
total=$(cat .devbundle/p[0-9]* | wc -c)
size="${1:-}"
if [ -z "$size" ]; then  # the largest chunk size whose last chunk (what split leaves over) fits beside the cache
    for ((s = room; s >= 8; s--)); do
        n=$(( (total + s * 1048576 - 1) / (s * 1048576) ))
        if [ $((total - (n - 1) * s * 1048576)) -le $((last_room * 1048576)) ]; then size=$s; break; fi
    done
    [ -n "$size" ] || { echo "devbundle_resplit.sh: no chunk size leaves room for the tree (${tree_mib} MiB) and the kernel cache" >&2; exit 1; }
fi
[ "$size" -ge 8 ] 2>/dev/null || { echo "devbundle_resplit.sh: chunk size must be a whole number of MiB >= 8 (got $size)" >&2; exit 2; }
read -r want target < .devbundle/manifest
have=$(ls .devbundle/p[0-9]* | wc -l)
[ "$have" -eq "$want" ] || { echo "devbundle_resplit.sh: manifest names $want chunks, $have are here" >&2; exit 1; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
# Every dependency in pyproject.toml that the GPU host's image lacks must be in the bundle (the host has torch,
# numpy, matplotlib, tensorboard and onnx; docs/training.md): a missing one costs a call that fails on the host.
cat .devbundle/p[0-9]* | tar tf - > "$tmp/wheels"
missing=$(python3 - "$tmp/wheels" <<'PY'
import re, sys, tomllib
host = {"torch", "numpy", "matplotlib", "tensorboard", "onnx"}
norm = lambda n: re.sub(r"[-_.]+", "_", n).lower()
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
wheels = {norm(w.split("-")[0]) for w in open(sys.argv[1]).read().split()}
name = lambda d: norm(re.match(r"[A-Za-z0-9_.-]+", d).group())
print(" ".join(f"'{d}'" for d in deps if name(d) not in host | wheels))
PY
)
[ -z "$missing" ] || { echo "devbundle_resplit.sh: the bundle lacks pyproject's $missing: bash ../shared/device/bundle.sh $missing" >&2; exit 1; }
cat .devbundle/p[0-9]* | split -b "${size}M" -d - "$tmp/p"
rm -f .devbundle/p[0-9]*
mv "$tmp"/p[0-9]* .devbundle/
printf '%s %s\n' "$(ls .devbundle/p[0-9]* | wc -l)" "$target" > .devbundle/manifest
echo "tracked tree ${tree_mib} MiB, kernel cache $((room - last_room)) MiB; chunks of ${size} MiB:"; ls -la .devbundle/p[0-9]*
