"""Several runs' training curves on shared axes, one line per run: the r-sweep's arms (docs/training.md, "The
r-sweep") or any runs of one task. A panel per measure, smoothed as analysis.curves draws it, against the iteration;
a climbing run's legend entry says where its levels first moved (a world promoted).

    python -m kleiyn_newton.analysis.compare --run r0.30=checkpoints/climb/r0.30 --run cgcl=DIR ... --out FIG.png
        [--last 1709] [--at 821]

--last drops what a run logged past that iteration (an arm trained on past the sweep's budget). --at N also prints
(Markdown) each run's means over the --window logged iterations up to N and, for climbing runs, the iterations of
analysis.curves' milestones up to N: the sweep's table of its arms "at the same iteration".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kleiyn_newton.analysis.curves import (
    MILESTONES, last_iteration, milestones, read_scalars, run_task, smooth, start_end_means,
)
from kleiyn_newton.cli import ArgumentParser, UserError, parse_labelled_path, run_main
from kleiyn_newton.plotting import pyplot, save

PANELS = {  # title -> the scalar tag drawn, per task
    "climb": {
        "success (3 m reached)": "Episode/success",
        "falls": "Episode/fell",
        "curriculum level": "Curriculum/level",
        "weight assist (gravity scale)": "Curriculum/weight",
        "highest waist [m]": "Episode/max_height",
        "climbing speed [m/s]": "Episode/climb_speed",
    },
    "walk": {
        "falls": "Episode/fell",
        "curriculum level": "Curriculum/level",
        "stairs-up level": "Curriculum/level_stairs_up",
        "distance walked [m]": "Episode/distance",
    },
}
FIRST_PROMOTION = MILESTONES[0][0]  # "levels first moved (a world promoted)"


def crop(scalars: dict, last: int | None) -> dict:
    """The scalars logged at iterations up to ``last`` (None: all); tags with none left are dropped."""
    if last is None:
        return scalars
    out = {}
    for tag, (steps, values, walls) in scalars.items():
        keep = steps <= last
        if keep.any():
            out[tag] = (steps[keep], values[keep], walls[keep])
    return out


def first_promotion(scalars: dict, window: int) -> int | None:
    """The iteration at which a climbing run's levels first moved, None if they never did (or it logged none)."""
    return next((it for label, it, _ in milestones(scalars, window) if label == FIRST_PROMOTION), None)


def plot(runs: list[tuple[str, dict]], task: str, out: Path, window: int, at: int | None = None) -> Path:
    plt = pyplot()
    panels = PANELS[task]
    cols = (len(panels) + 1) // 2
    fig, axes = plt.subplots(2, cols, figsize=(4.6 * cols, 6.8), sharex=True)
    for i, (label, scalars) in enumerate(runs):
        if task == "climb":
            it = first_promotion(scalars, window)
            label = f"{label} (levels from {it})" if it is not None else f"{label} (levels never moved)"
        for ax, tag in zip(axes.flat, panels.values()):
            if tag in scalars:
                steps, values, _ = scalars[tag]
                ax.plot(steps, smooth(values, window), color=f"C{i}", linewidth=1.2, label=label)
    for ax, title in zip(axes.flat, panels):
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        if at is not None:
            ax.axvline(at, color="0.4", linestyle=":", linewidth=1.0)
    for ax in axes[-1]:
        ax.set_xlabel("PPO iteration")
    axes.flat[0].legend(fontsize=7, loc="best")
    dotted = "" if at is None else f"; dotted: iteration {at}"
    fig.suptitle(f"training curves, smoothed over {window} iterations{dotted}", fontsize=11)
    return save(fig, out, dpi=110)


def table_at(runs: list[tuple[str, dict]], task: str, at: int, window: int) -> list[str]:
    """Markdown rows: per run the last iteration logged up to ``at``, (climbing) the milestones' iterations up to it,
    and each panel's mean over the ``window`` logged iterations up to it."""
    panels = PANELS[task]
    names = [label for label, _, _, _ in MILESTONES] if task == "climb" else []
    lines = ["| run | iterations to | " + " | ".join(names + list(panels)) + " |",
             "|---" * (2 + len(names) + len(panels)) + "|"]
    for label, scalars in runs:
        upto = crop(scalars, at)
        if not upto:
            raise UserError(f"--at {at}: run {label!r} logged no iteration up to it")
        when = {name: it for name, it, _ in milestones(upto, window)}
        cells = [label, str(last_iteration(upto))]
        cells += ["-" if name not in when else f"not by {at}" if when[name] is None else str(when[name])
                  for name in names]
        means = {tag: end for tag, _, end, _, _ in start_end_means(upto, list(panels.values()), None, at, window)}
        cells += [f"{means[tag]:.3g}" if tag in means else "-" for tag in panels.values()]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.compare", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", action="append", required=True, metavar="LABEL=DIR",
                   help="a run directory of train.py (its events.out.tfevents.* files) and its label (repeat)")
    p.add_argument("--out", required=True, help="PNG path")
    p.add_argument("--window", type=int, default=20,
                   help="moving-average window in iterations, and --at's span (default: 20)")
    p.add_argument("--last", type=int, default=None, help="drop the iterations after this one")
    p.add_argument("--at", type=int, default=None,
                   help="also print each run's means over the --window iterations up to this one")
    args = p.parse_args(argv)
    if args.window < 1:
        raise UserError(f"--window must be at least 1, got {args.window}")
    if args.at is not None and args.last is not None and args.at > args.last:
        raise UserError(f"--at {args.at} lies past --last {args.last}")
    named = [parse_labelled_path("--run", text, "r0.26=checkpoints/climb/r0.26") for text in args.run]
    labels = [label for label, _ in named]
    if len(set(labels)) < len(labels):
        raise UserError(f"--run: each label once, got {', '.join(labels)}")
    tasks = {}
    for label, path in named:
        if not Path(path).is_dir():
            raise UserError(f"--run {label}={path}: not a directory")
        tasks[label] = run_task(Path(path))
    if len(set(tasks.values())) > 1:
        raise UserError("--run: the runs trained different tasks (" +
                        ", ".join(f"{label}: {task}" for label, task in tasks.items()) + ")")
    task = next(iter(tasks.values()))
    runs = []
    for label, path in named:
        scalars = crop(read_scalars(Path(path)), args.last)
        if not scalars:
            raise UserError(f"--run {label}={path}: no iteration logged up to --last {args.last}")
        runs.append((label, scalars))
    out = plot(runs, task, Path(args.out), args.window, args.at)
    print(f"wrote {out}")
    if args.at is not None:
        print("\n".join(table_at(runs, task, args.at, args.window)))
        print(f"(means over the last {args.window} logged iterations up to {args.at})")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
