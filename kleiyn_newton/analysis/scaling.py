"""Multi-GPU scaling (issue 9): runs of one task trained with K = 1, 2 (4) processes of ``torchrun`` and the same
worlds per GPU, side by side. The table: samples per second (rsl-rl's Perf/total_fps, all ranks' samples), per GPU,
and the efficiency (samples/s per GPU relative to the K = 1 run); the figure: the success rate (or --tag) against the
training time, which shows what the extra samples buy per minute of wall clock.

    NCCL_NVLS_ENABLE=0 torchrun --standalone --nproc_per_node=K train.py --task climb --num-envs N --run-name kK
    python -m kleiyn_newton.analysis.scaling logs/climb/k1 logs/climb/k2 [--out docs]

(scripts/multigpu_scaling.sh runs both steps on a GPU machine.) K and the card names come from each run's config.json
(train.py records them). The training time is collection + update summed over the run's iterations, as in
analysis.curves: environment builds and kernel compiles are not counted. Writes scaling.png and scaling.json into
--out and prints the table (Markdown).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.analysis import format_or_dash
from kleiyn_newton.analysis.curves import read_scalars, smooth, training_hours
from kleiyn_newton.cli import ArgumentParser, UserError, run_main
from kleiyn_newton.paths import RUN_CONFIG_FILE
from kleiyn_newton.plotting import pyplot, save

FPS_TAG = "Perf/total_fps"


def run_layout(run_dir: Path) -> dict:
    """A run's processes (K), their devices and worlds per process, from its config.json (runs saved before train.py
    recorded the processes count as one)."""
    path = run_dir / RUN_CONFIG_FILE
    if not path.is_file():
        raise UserError(f"no {RUN_CONFIG_FILE} in {run_dir}: not a kleiyn-newton run directory")
    try:
        data = json.loads(path.read_text())
        k = int(data.get("processes", 1))
        return {"run": str(run_dir), "task": data["env"]["task"], "processes": k,
                "devices": list(data.get("devices", ["?"] * k)), "worlds_per_process": int(data["env"]["num_envs"])}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise UserError(f"cannot read the run layout from {path}: {exc}") from exc


def throughput(scalars: dict, skip: int, run_dir: Path) -> tuple[float, int]:
    """(median samples per second of all ranks, iterations it is taken over), past the run's first ``skip`` logged
    iterations (the first ones carry graph capture and first-use compiles)."""
    if FPS_TAG not in scalars:
        raise UserError(f"{run_dir} logged no {FPS_TAG}")
    fps = scalars[FPS_TAG][1][skip:]
    if len(fps) == 0:
        raise UserError(f"--skip {skip} leaves none of the {len(scalars[FPS_TAG][1])} logged iterations of {run_dir}")
    return float(np.median(fps)), len(fps)


def scaling_rows(runs: list[dict]) -> list[dict]:
    """The table's rows, by K: each run's samples/s (``samples_per_s``) per GPU and the efficiency against the K = 1
    run, which must be there; one run per K, each of one task, stepping the same worlds per GPU on the same kind of
    card (the issue's comparison)."""
    tasks = {run["task"] for run in runs}
    if len(tasks) > 1:
        raise UserError(f"the runs train different tasks: {sorted(tasks)}")
    worlds = {run["worlds_per_process"] for run in runs}
    if len(worlds) > 1:
        raise UserError(f"the runs step {sorted(worlds)} worlds per GPU: compare runs with the same worlds per GPU")
    ks = [run["processes"] for run in runs]
    if len(set(ks)) < len(ks):
        raise UserError(f"two runs with the same K among K = {sorted(ks)}: give one run per K")
    cards = {name for run in runs for name in run["devices"]}
    if len(cards) > 1:
        raise UserError(f"the runs trained on different devices ({', '.join(sorted(cards))}): compare one kind of card")
    single = [run["samples_per_s"] for run in runs if run["processes"] == 1]
    if not single:
        raise UserError("no run with K = 1 (one process): the efficiency is relative to it")
    rows = []
    for run in sorted(runs, key=lambda run: run["processes"]):
        per_gpu = run["samples_per_s"] / run["processes"]
        rows.append({**run, "samples_per_s_per_gpu": per_gpu, "efficiency": per_gpu / single[0]})
    return rows


def plot(curves: list[tuple[dict, np.ndarray, np.ndarray]], tag: str, out: Path, window: int) -> Path:
    """``tag`` against the training time [min], one line per run (smoothed over ``window`` iterations)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for lay, minutes, values in curves:
        names = sorted(set(lay["devices"]))
        ax.plot(minutes, smooth(values, window),
                label=f"K = {lay['processes']} ({lay['worlds_per_process']} worlds per GPU; {', '.join(names)})")
    ax.set_xlabel("training time (collection + update) [min]")
    ax.set_ylabel(tag.split("/")[-1].replace("_", " "))
    ax.set_title(f"{tag} against training time (smoothed over {window} iterations)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, out)


def run_hours(scalars: dict, run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """analysis.curves.training_hours, or a one-line error for a run that logged no timings."""
    if not {"Perf/collection_time", "Perf/learning_time"} <= scalars.keys():
        raise UserError(f"{run_dir} logged no Perf/collection_time and Perf/learning_time")
    return training_hours(scalars)


def curve(scalars: dict, tag: str, run_dir: Path, steps: np.ndarray,
          hours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(training minutes, values) of ``tag`` at the iterations that logged it, placed by ``run_hours``' steps and
    hours."""
    if tag not in scalars:
        raise UserError(f"{run_dir} logged no {tag} (pick another --tag)")
    tag_steps, values, _ = scalars[tag]
    keep = np.isin(tag_steps, steps)
    return hours[np.searchsorted(steps, tag_steps[keep])] * 60.0, values[keep]


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.scaling", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="RUN", help="run directories of train.py, one per K (one with K = 1)")
    p.add_argument("--tag", default="Episode/success",
                   help="the scalar drawn against training time (default: Episode/success)")
    p.add_argument("--skip", type=int, default=1,
                   help="logged iterations left out of the samples/s median at each run's start (default: 1)")
    p.add_argument("--window", type=int, default=20, help="moving-average window of the curves (default: 20)")
    p.add_argument("--out", default="docs", help="output directory (default: docs)")
    args = p.parse_args(argv)
    if args.skip < 0 or args.window < 1:
        raise UserError("--skip must be at least 0 and --window at least 1")
    run_dirs = [Path(r) for r in args.runs]
    for r in run_dirs:
        if not r.is_dir():
            raise UserError(f"not a directory: {r}")
    runs, curves = [], []
    for r in run_dirs:
        layout, scalars = run_layout(r), read_scalars(r)
        fps, n = throughput(scalars, args.skip, r)
        steps, hours = run_hours(scalars, r)
        minutes, values = curve(scalars, args.tag, r, steps, hours)
        curves.append((layout, minutes, values))
        runs.append({**layout, "samples_per_s": fps, "median_over_iterations": n,
                     "training_minutes": float(hours[-1] * 60.0), "tag": args.tag,
                     "last_window_mean": float(values[-args.window:].mean()) if len(values) else None})
    rows = scaling_rows(runs)
    out = Path(args.out)
    figure = plot(curves, args.tag, out / "scaling.png", args.window)
    (out / "scaling.json").write_text(json.dumps({"rows": rows, "skip": args.skip, "window": args.window}, indent=2))
    print(f"| K | GPUs | worlds per GPU | samples/s | per GPU | efficiency | training time [min] | "
          f"{args.tag}, last {args.window} |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        last = format_or_dash(r["last_window_mean"])
        print(f"| {r['processes']} | {', '.join(r['devices'])} | {r['worlds_per_process']} | {r['samples_per_s']:,.0f} "
              f"| {r['samples_per_s_per_gpu']:,.0f} | {r['efficiency']:.2f} | {r['training_minutes']:.1f} | {last} |")
    print(f"wrote {figure}, {out / 'scaling.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
