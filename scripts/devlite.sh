#!/usr/bin/env bash
# A GPU call carries the tracked tree beside one bundle chunk, 64 MiB in all, and most of the tree is docs/ and kept
# runs, which a training call does not need. This checks out a throwaway branch `devlite` of HEAD without docs/ and
# without the kept runs not named, and re-splits the bundle for the smaller tree: larger chunks, fewer install calls
# (thirty-seventh session: the 46 MiB tree left room for 13 chunks of 17 MiB, the 9.5 MiB one for 5 of 52).
#   bash scripts/devlite.sh [checkpoints/TASK/RUN ...]     (the kept runs the calls resume or fork)
# Make the GPU calls from it, then `git checkout main` (the bundle, git-ignored, stays; re-split it there).
set -euo pipefail
if [ -n "$(git status --porcelain --untracked-files=no)" ]; then
    echo "devlite.sh: commit first (the branch is made from HEAD)" >&2
    exit 1
fi
if [ "$(git rev-parse --abbrev-ref HEAD)" = devlite ]; then
    echo "devlite.sh: on devlite already; git checkout main first (the branch is made from it)" >&2
    exit 1
fi
runs=()
for run in "$@"; do
    run="${run#./}" && run="${run%/}"  # as checkpoints/*/*/ lists it: tab completion's trailing / would drop the run
    [ -d "$run" ] || { echo "devlite.sh: no kept run $run" >&2; exit 2; }
    runs+=("$run")
done
keep=" ${runs[*]} "
base=$(git rev-parse --abbrev-ref HEAD)
git checkout -q -B devlite HEAD
drop=(docs)
for run in checkpoints/*/*/; do
    run="${run%/}"
    [[ "$keep" == *" $run "* ]] || drop+=("$run")
done
git rm -rq "${drop[@]}"
for run in "${runs[@]}"; do  # every named run still there
    if ! compgen -G "$run/model_*.pt" > /dev/null; then
        echo "devlite.sh: $run lost its checkpoint; back on $base" >&2
        git reset -q --hard && git checkout -q "$base" && exit 3
    fi
done
git commit -qm "devlite: the tree a GPU call needs (scripts/devlite.sh; not for main)"
bash scripts/devbundle_resplit.sh
