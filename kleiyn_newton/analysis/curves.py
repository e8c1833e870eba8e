"""Training curves of a run as one PNG: the TensorBoard scalars that say whether a policy learns, against the
iteration (and, on a second axis, the wall-clock training time summed over resumed chunks).

    python -m kleiyn_newton.analysis.curves logs/climb/RUN [--out docs/training_climb.png]

With --table it also prints (Markdown) each plotted tag's mean over the first and the last --window logged
iterations between --first and --last: the "start -> end" rows of docs/training.md's tables; and those iterations'
training time (collection + update) and median samples per second. With --milestones it prints the iterations at
which the climbing curriculum's milestones were first passed (the r-sweep's "levels first moved" and the like).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.cli import ArgumentParser, UserError, run_main
from kleiyn_newton.paths import RUN_CONFIG_FILE
from kleiyn_newton.plotting import pyplot, save

PANELS = {  # title -> scalar tags drawn in it
    "climb": {
        "mean reward": ["Train/mean_reward"],
        "episode outcome": ["Episode/success", "Episode/fell", "Episode/time_out"],
        "curriculum level": ["Curriculum/level"],
        "weight assist (gravity scale)": ["Curriculum/weight", "Curriculum/full_weight_share"],
        "highest waist [m]": ["Episode/max_height"],
        "climbing speed [m/s]": ["Episode/climb_speed"],
        "episode length [s]": ["Episode/length_s"],
        "action std": ["Policy/mean_std"],
    },
    "walk": {
        "mean reward": ["Train/mean_reward"],
        "episode outcome": ["Episode/fell", "Episode/time_out"],
        "curriculum level": ["Curriculum/level"],
        "distance walked [m]": ["Episode/distance"],
        "tracking reward": ["Episode_Reward/tracking_lin_vel", "Episode_Reward/tracking_ang_vel"],
        "episode length [s]": ["Episode/length_s"],
        "action std": ["Policy/mean_std"],
    },
}

# The climbing curriculum's milestones its runs are compared by (the r-sweep's arms in docs/training.md): label,
# tag, threshold, and whether the tag's --window moving average (True) or its raw value (False) must exceed it. A
# world's promotion shows in the raw level at once; the weight and the levels as a whole are read smoothed, as the
# figures draw them. The walking levels move both ways from the start, so they have none.
MILESTONES = [
    ("levels first moved (a world promoted)", "Curriculum/level", 0.0, False),
    ("half the worlds at full weight", "Curriculum/full_weight_share", 0.5, True),
    ("mean level past 8", "Curriculum/level", 8.0, True),
]


def event_file_order(path: Path) -> tuple[float, float]:
    """Chunks in the order they trained: by the creation time that TensorBoard writes into the file's name
    (events.out.tfevents.<unix time>.<host>.<pid>.<n>), not the file's mtime, which a git checkout or a copy resets;
    the mtime only for a name without one."""
    fields = path.name.split(".")
    stamp = fields[3] if len(fields) > 3 else ""
    return (float(stamp), 0.0) if stamp.isdigit() else (float("inf"), path.stat().st_mtime)


def read_scalars(run_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """tag -> (iterations, values, wall times) over all event files of a run (one per resumed chunk); where
    chunks overlap (a resume repeats no iteration, but a crashed chunk may) the later file wins."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: PLC0415

    files = sorted(run_dir.glob("events.out.tfevents.*"), key=event_file_order)
    if not files:
        raise UserError(f"no TensorBoard event files in {run_dir}")
    merged: dict[str, dict[int, tuple[float, float]]] = {}
    for path in files:
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            for e in acc.Scalars(tag):
                merged.setdefault(tag, {})[e.step] = (e.value, e.wall_time)
    out = {}
    for tag, points in merged.items():
        steps = np.array(sorted(points))
        out[tag] = (steps, np.array([points[s][0] for s in steps]), np.array([points[s][1] for s in steps]))
    return out


def training_hours(scalars: dict, tag: str = "Perf/collection_time") -> tuple[np.ndarray, np.ndarray]:
    """Iterations and the cumulative training time [h] at each: collection + learning time per iteration summed
    (environment builds and the gaps between chunks are not counted)."""
    steps, collect, _ = scalars[tag]
    _, learn, _ = scalars["Perf/learning_time"]
    return steps, np.cumsum(collect + learn) / 3600.0


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(values) < window:
        return values
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, values[0]), values])
    return np.convolve(padded, kernel, mode="valid")


def start_end_means(scalars: dict, tags: list[str], first: int | None = None, last: int | None = None,
                    window: int = 20) -> list[tuple[str, float, float, int, int]]:
    """(tag, mean of the first `window` logged iterations, mean of the last `window`, first and last iteration) for
    each of `tags` the run logged within [first, last] (either bound may be None: open)."""
    rows = []
    for tag in tags:
        if tag not in scalars:
            continue
        steps, values, _ = scalars[tag]
        keep = (steps >= (-np.inf if first is None else first)) & (steps <= (np.inf if last is None else last))
        steps, values = steps[keep], values[keep]
        if len(steps):
            rows.append((tag, float(values[:window].mean()), float(values[-window:].mean()), int(steps[0]),
                         int(steps[-1])))
    return rows


def span_timing(scalars: dict, first: int | None = None, last: int | None = None) -> tuple[int, float, float] | None:
    """Over the logged iterations within [first, last]: their count, their training time [min] (collection + update,
    as training_hours) and the median samples per second (rsl-rl's Perf/total_fps); None for a run that logged no
    timings there. A chunk's cost in docs/training.md."""
    if not {"Perf/collection_time", "Perf/learning_time", "Perf/total_fps"} <= scalars.keys():
        return None
    steps, collect, _ = scalars["Perf/collection_time"]
    _, learn, _ = scalars["Perf/learning_time"]
    fps_steps, fps, _ = scalars["Perf/total_fps"]
    lo, hi = -np.inf if first is None else first, np.inf if last is None else last
    keep = (steps >= lo) & (steps <= hi)
    keep_fps = (fps_steps >= lo) & (fps_steps <= hi)
    if not keep.any():
        return None
    median_fps = float(np.median(fps[keep_fps])) if keep_fps.any() else float("nan")  # no throughput logged there
    return int(keep.sum()), float((collect[keep] + learn[keep]).sum() / 60.0), median_fps


def last_iteration(scalars: dict) -> int:
    """The last iteration the run logged, over all its tags."""
    return int(max(steps[-1] for steps, _, _ in scalars.values()))


def milestones(scalars: dict, window: int = 20) -> list[tuple[str, int | None, bool]]:
    """(label, first iteration past the threshold or None if never, whether it was past already at the run's first
    logged iteration: a fork or a run started on a higher level) for each MILESTONES entry whose tag the run logged."""
    rows = []
    for label, tag, threshold, smoothed in MILESTONES:
        if tag not in scalars:
            continue
        steps, values, _ = scalars[tag]
        past = (smooth(values, window) if smoothed else values) > threshold
        rows.append((label, int(steps[np.argmax(past)]) if past.any() else None, bool(past[0])))
    return rows


def run_task(run_dir: Path) -> str:
    """The task a run trained (its config.json; both tasks log the same episode statistics, so the tags cannot
    tell); "climb" for a directory without one."""
    path = run_dir / RUN_CONFIG_FILE
    if not path.is_file():
        return "climb"
    try:
        task = json.loads(path.read_text())["env"]["task"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise UserError(f"cannot read the task from {path}: {exc}") from exc
    if task not in PANELS:
        raise UserError(f"{path}: unknown task {task!r}")
    return task


def heading(run_name: str, scalars: dict, window: int) -> str | None:
    """The figure's title: the iterations this run directory trained (a run forked from another one's checkpoint
    starts past 0) and their training time; None for a run that logged no timings."""
    if "Perf/collection_time" not in scalars or "Perf/learning_time" not in scalars:
        return None
    steps, hours = training_hours(scalars)
    return (f"{run_name}: iterations {steps[0]}-{steps[-1]} ({len(steps)} logged), {hours[-1] * 60:.1f} min of "
            f"training (collection + update; smoothed over {window} iterations)")


def plot(run_dir: Path, out: Path, task: str | None = None, window: int = 20, scalars: dict | None = None) -> Path:
    plt = pyplot()
    scalars = scalars if scalars is not None else read_scalars(run_dir)
    task = task or run_task(run_dir)
    panels = PANELS[task]
    cols = (len(panels) + 1) // 2
    fig, axes = plt.subplots(2, cols, figsize=(4.3 * cols, 6.5), sharex=True)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (title, tags) in zip(axes.flat, panels.items()):
        for tag in tags:
            if tag in scalars:
                steps, values, _ = scalars[tag]
                ax.plot(steps, smooth(values, window), label=tag.split("/")[-1])
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0] and len(tags) > 1:  # none when the run logged none of the tags
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("PPO iteration")
    if len(panels) % 2:  # the panel above the hidden one carries the iteration axis
        axes[0, -1].xaxis.set_tick_params(labelbottom=True)
        axes[0, -1].set_xlabel("PPO iteration")
    text = heading(run_dir.name, scalars, window)
    if text:
        fig.suptitle(text, fontsize=11)
    return save(fig, out, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.curves", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="a run directory of train.py (holding events.out.tfevents.* files)")
    p.add_argument("--out", default=None, help="PNG path (default: RUN_DIR/curves.png)")
    p.add_argument("--window", type=int, default=20,
                   help="moving-average window in iterations, and --table's span (default: 20)")
    p.add_argument("--table", action="store_true",
                   help="also print each plotted tag's mean over the first and last --window iterations")
    p.add_argument("--first", type=int, default=None, help="--table: skip iterations before this one")
    p.add_argument("--last", type=int, default=None, help="--table: skip iterations after this one")
    p.add_argument("--milestones", action="store_true",
                   help="also print the iteration at which each of the climbing curriculum's milestones was "
                        "first passed")
    args = p.parse_args(argv)
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise UserError(f"not a directory: {run_dir}")
    if (args.table or args.milestones) and args.window < 1:
        raise UserError(f"--table and --milestones need --window of at least 1, got {args.window}")
    task = run_task(run_dir)  # before the events are read: a bad config.json fails at once
    if args.milestones and task != "climb":
        raise UserError("--milestones: only the climbing curriculum has milestones (the walking levels move both ways)")
    scalars = read_scalars(run_dir)
    out = plot(run_dir, Path(args.out) if args.out else run_dir / "curves.png", task=task, window=args.window,
               scalars=scalars)
    print(f"wrote {out}")
    if args.table:
        tags = [tag for panel in PANELS[task].values() for tag in panel]
        rows = start_end_means(scalars, tags, args.first, args.last, args.window)
        if not rows:  # as analysis.checkpoints does for an empty range, rather than print a header alone
            since = "the start" if args.first is None else args.first
            until = "the end" if args.last is None else args.last
            raise UserError(f"--table: no logged iteration between {since} and {until} in {run_dir}")
        print(f"| tag | first {args.window} | last {args.window} | iterations |")
        print("|---|---|---|---|")
        for tag, start, end, lo, hi in rows:
            print(f"| {tag} | {start:.3f} | {end:.3f} | {lo}-{hi} |")
        timing = span_timing(scalars, args.first, args.last)
        if timing:
            n, minutes, fps = timing
            print(f"{n} iterations logged, {minutes:.1f} min of collection + update, median {fps:,.0f} samples/s")
    if args.milestones:
        last = last_iteration(scalars)
        for label, it, from_start in milestones(scalars, args.window):
            when = f"not by {last}" if it is None else f"already at {it}, the first logged iteration" if from_start \
                else str(it)
            print(f"{label}: {when}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
