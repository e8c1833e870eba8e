"""A climbing run's checkpoints side by side: every checkpoint of one or more runs, some iterations apart, evaluated
on the same chimney from the same starts, so that a run's trend shows apart from one checkpoint's luck (two
checkpoints 50 iterations apart can differ by as much as two training recipes).

    python -m kleiyn_newton.analysis.checkpoints logs/climb/RUN [logs/climb/OTHER checkpoints/climb/KEPT ...] \\
        --every 500 --radius 0.3 --roughness 0 --num-envs 32

A run directory contributes its checkpoints at least --every iterations apart (the first and the last always); a
checkpoint file contributes itself. Each checkpoint runs under its own run's configuration (with --set applied), as
play.py would, from the same seed. Writes into --out (default docs/): NAME.png (highest waist, success and falls
against the iteration, one line per run) and NAME.json, and prints the table (Markdown).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kleiyn_newton import terrain as T
from kleiyn_newton.analysis import format_or_dash
from kleiyn_newton.cli import (
    ArgumentParser, UserError, add_env_overrides_arg, add_evaluation_args, check_braced_share, check_env_overrides,
    check_evaluation_args, check_within, load_stack, run_main,
)
from kleiyn_newton.plotting import pyplot, save

if TYPE_CHECKING:
    from kleiyn_newton.tasks import EnvConfig


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.checkpoints", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="RUN", help="run directories or checkpoint files of climbing policies")
    p.add_argument("--every", type=int, default=500,
                   help="iterations at least between two checkpoints of a run (default: 500)")
    p.add_argument("--first", type=int, default=None, help="skip checkpoints before this iteration")
    p.add_argument("--last", type=int, default=None, help="skip checkpoints after this iteration")
    p.add_argument("--wall-width", type=float, default=0.90, help="chimney width [m] (default: 0.90)")
    p.add_argument("--radius", type=float, default=0.3,
                   help="wall-floor arc radius [m] (default: 0.3, the curriculum's first level)")
    p.add_argument("--roughness", type=float, default=0.0, help="wall roughness amplitude [m] (default: 0)")
    p.add_argument("--vz", type=float, default=0.5, help="commanded v_z [m/s] (default: 0.5)")
    p.add_argument("--braced-starts", type=float, default=0.0, metavar="SHARE",
                   help="share of episodes that start braced on the walls (default: 0, from the floor)")
    add_env_overrides_arg(p, "for every checkpoint, e.g. env.gravity=8.83")
    p.add_argument("--name", default="checkpoint_series", help="output file stem (default: checkpoint_series)")
    add_evaluation_args(p, 10.0)
    return p


def spaced(iterations: list[int], every: int, first: int | None = None, last: int | None = None) -> list[int]:
    """Indices into the ascending ``iterations`` within [first, last]: the first one, then each next one at least
    ``every`` iterations after the previous pick, and the last one always."""
    inside = [i for i, it in enumerate(iterations)
              if (first is None or it >= first) and (last is None or it <= last)]
    picks: list[int] = []
    for i in inside:
        if not picks or iterations[i] - iterations[picks[-1]] >= every:
            picks.append(i)
    if inside and picks[-1] != inside[-1]:
        picks.append(inside[-1])
    return picks


def pick_checkpoints(run: str, args) -> list[tuple[Path, EnvConfig, dict]]:
    """The run's picks, each with its run's configuration (--set applied), every file read: a damaged checkpoint or
    a walking run fails here, before the first of many evaluations."""
    from kleiyn_newton import training as tr  # noqa: PLC0415

    found = tr.list_checkpoints(run)
    picks = []
    for i in spaced([tr.checkpoint_iteration(p) for p in found], args.every, args.first, args.last):
        tr.read_checkpoint(found[i])
        train_env, train_cfg = tr.load_task_config(found[i], "climb")
        tr.apply_overrides(train_env, train_cfg, args.set)
        picks.append((found[i], train_env, train_cfg))
    if not picks:
        print(f"{run}: no checkpoint between iterations {args.first} and {args.last}, skipped", flush=True)
    return picks


def evaluate(ckpt: Path, train_env: EnvConfig, train_cfg: dict, args, device: str) -> dict:
    """One checkpoint on the chimney under its (overridden) run configuration: climb_metrics of its episodes."""
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR  # noqa: PLC0415

    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints both networks at every load
        env, _, trace = ev.climb_condition(
            ckpt, train_env, train_cfg, args.wall_width, [args.vz], num_envs=args.num_envs, duration=args.duration,
            device=device, seed=args.seed, radius=args.radius, roughness=args.roughness,
            braced_starts=args.braced_starts, stochastic=args.stochastic, cache=CACHE_DIR)
    del env
    return ev.climb_metrics(trace, np.arange(args.num_envs))


def run_label(path: Path) -> str:
    return path.parent.name


def plot(rows: list[dict], title: str, path: Path) -> Path:
    plt = pyplot()
    fig, (ax_h, ax_s) = plt.subplots(1, 2, figsize=(11, 3.8))
    for k, label in enumerate(dict.fromkeys(r["run"] for r in rows)):
        sel = [r for r in rows if r["run"] == label]
        it = [r["iteration"] for r in sel]
        color = f"C{k}"
        ax_h.plot(it, [r["max_height_m"] for r in sel], "o-", color=color, label=label)
        ax_s.plot(it, [r["success_rate"] for r in sel], "o-", color=color, label=f"{label}: success")
        ax_s.plot(it, [r["falls"] / r["episodes"] for r in sel], "x--", color=color, label=f"{label}: falls")
    ax_h.set_ylabel("highest waist, mean over episodes [m]")
    ax_s.set_ylabel("share of episodes")
    ax_s.set_ylim(-0.05, 1.05)
    for ax in (ax_h, ax_s):
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return save(fig, path)


def markdown(rows: list[dict]) -> str:
    out = ["| run | iteration | highest waist [m] | success | climbing speed [m/s] | falls |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        speed = format_or_dash(r["mean_climb_speed_mps"])
        out.append(f"| {r['run']} | {r['iteration']} | {r['max_height_m']:.2f} | {r['success_rate']:.2f} | {speed} | "
                   f"{r['falls']}/{r['episodes']} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_args(args)
    if args.every < 1:
        raise UserError(f"--every must be a positive number of iterations, got {args.every}")
    check_braced_share(args.braced_starts)
    check_env_overrides(args.set)
    check_within("--wall-width", args.wall_width, T.EVAL_WIDTH_RANGE, "the chimney terrain")
    check_within("--radius", args.radius, T.EVAL_RADIUS_RANGE, "the chimney terrain")
    check_within("--roughness", args.roughness, T.EVAL_ROUGHNESS_RANGE, "the chimney terrain")
    from kleiyn_newton import training as tr  # noqa: PLC0415

    series = [pick_checkpoints(run, args) for run in args.runs]
    if not any(series):
        raise UserError(f"no checkpoint between iterations {args.first} and {args.last} in any RUN")
    device = load_stack(args.device)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    total = sum(len(s) for s in series)
    for ckpt, train_env, train_cfg in (pick for s in series for pick in s):
        print(f"[{len(rows) + 1}/{total}] {ckpt}", flush=True)
        rows.append({"run": run_label(ckpt), "checkpoint": str(ckpt), "iteration": tr.checkpoint_iteration(ckpt),
                     **evaluate(ckpt, train_env, train_cfg, args, device)})
        r = rows[-1]
        print(f"  highest waist {r['max_height_m']:.2f} m, success {r['success_rate']:.2f}, "
              f"falls {r['falls']}/{r['episodes']}", flush=True)
    start = f"{100 * args.braced_starts:.0f} % braced starts" if args.braced_starts else "from the floor"
    title = (f"{args.wall_width:.2f} m walls, r = {args.radius} m, roughness {1000 * args.roughness:.0f} mm, "
             f"v_z_ref {args.vz} m/s, {start}, {args.num_envs} episodes of {args.duration:g} s"
             + (", sampled actions" if args.stochastic else "")
             + (f", {' '.join(args.set)}" if args.set else ""))
    fig = plot(rows, title, out / f"{args.name}.png")
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415

    ev.write_json(out / f"{args.name}.json", {"condition": title, "device": device, "rows": rows})
    print(markdown(rows))
    print(f"wrote {fig}, {out / f'{args.name}.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
