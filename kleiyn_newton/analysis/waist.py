"""Waist ablation (paper, "Waist ablation"): the policy with the active waist against the one trained with it
locked, same rewards, algorithm and budget. Both climb chimneys of several widths at several commanded speeds; the
tracking score (mean of the tracking-velocity term f(x, 0.01)) per condition is the paper's bar chart, v_z(t) at one
speed shows the upward spikes at the stance-to-swing transitions (measured per condition: how far each episode's 95th
percentile of v_z rises above its median), and the joint torques say whether the waist relieves the legs on narrow
walls.

    python -m kleiyn_newton.analysis.waist --waist checkpoints/climb --no-waist checkpoints/climb_no_waist

Writes into --out (default docs/): waist_tracking.png, waist_vz.png, waist_torques.png, waist.json, and prints the
tables (Markdown).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.analysis import format_or_dash
from kleiyn_newton.cli import (
    ArgumentParser, UserError, add_evaluation_args, add_wall_args, check_evaluation_args, check_wall_args, load_stack,
    run_main,
)
from kleiyn_newton.plotting import band, pyplot, save

PAPER = ("paper: the waist model scores higher on every wall, more so on narrower walls, and shows sharper upward "
         "velocity spikes at the stance-to-swing transitions")
MODELS = ("waist", "no_waist")


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.waist", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--waist", required=True, help="checkpoint (or run directory) of the active-waist policy")
    p.add_argument("--no-waist", required=True, help="checkpoint (or run directory) of the locked-waist policy")
    p.add_argument("--wall-width", type=float, nargs="+", default=[0.80, 0.90, 1.00, 1.10], metavar="W")
    p.add_argument("--vz", type=float, nargs="+", default=[0.2, 0.3, 0.4, 0.5])
    p.add_argument("--vz-trace", type=float, default=0.4, help="speed of the v_z(t) comparison (default: 0.4)")
    add_wall_args(p)
    add_evaluation_args(p, 5.0, "seconds per episode (paper: 5)")
    return p


def evaluate(ckpts: dict[str, Path], args, device: str) -> tuple[list[dict], dict]:
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import robot  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR  # noqa: PLC0415

    rows, traces = [], {}
    for model, ckpt in ckpts.items():
        train_env, train_cfg = tr.load_config(ckpt.parent)
        if train_env.waist != (model == "waist"):
            raise UserError(f"--{model.replace('_', '-')} {ckpt}: that run was trained "
                            f"{'with' if train_env.waist else 'without'} the waist")
        for width in args.wall_width:
            env, _, trace = ev.climb_condition(
                ckpt, train_env, train_cfg, width, args.vz, num_envs=args.num_envs, duration=args.duration,
                device=device, seed=args.seed, torques=True, cache=CACHE_DIR, roughness=args.roughness,
                boxes=args.boxes, wall_seeds=args.wall_seeds, first_wall_seed=args.first_wall_seed,
                stochastic=args.stochastic)
            for k, vz in enumerate(args.vz):
                sel = ev.speed_worlds(k, args.num_envs)
                tau = ev.torque_stats(trace, sel)
                rows.append({"model": model, "wall_width_m": width, "vz_ref_mps": vz,
                             "tracking_score": ev.tracking_score(trace, sel),
                             "vz_spike_mps": ev.vz_spike(trace, sel),
                             **{f"climb_{key}": v for key, v in ev.climb_metrics(trace, sel).items()},
                             "torque_mean": dict(zip(robot.JOINT_NAMES, tau["mean"].tolist())),
                             "torque_peak": dict(zip(robot.JOINT_NAMES, tau["peak"].tolist()))})
                if abs(vz - args.vz_trace) < 1e-9:
                    traces[(model, width)] = (trace, sel)
            del env
    return rows, traces


def plot_tracking(rows: list[dict], widths, speeds, path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, len(widths), figsize=(3.2 * len(widths), 3.4), sharey=True)
    axes = np.atleast_1d(axes)
    bar = 0.38
    for ax, width in zip(axes, widths):
        for m, model in enumerate(MODELS):
            scores = [next(r["tracking_score"] for r in rows if r["model"] == model and r["wall_width_m"] == width
                           and r["vz_ref_mps"] == vz) for vz in speeds]
            ax.bar(np.arange(len(speeds)) + (m - 0.5) * bar, scores, bar, label=model.replace("_", " "))
        ax.set_xticks(np.arange(len(speeds)), [f"{v:.1f}" for v in speeds])
        ax.set_title(f"wall {width * 1000:.0f} mm", fontsize=10)
        ax.set_xlabel("v_z_ref [m/s]")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("tracking score")
    axes[0].legend(fontsize=8)
    return save(fig, path)


def plot_vz(traces: dict, widths, vz_ref: float, path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(len(widths), 1, figsize=(8, 2.2 * len(widths)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, width in zip(axes, widths):
        for model, color in zip(MODELS, ("tab:blue", "tab:orange")):
            if (model, width) in traces:
                tr, sel = traces[(model, width)]
                t = (np.arange(tr["vz"].shape[0]) + 1) * tr["dt"]
                band(ax, t, tr["vz"][:, sel], tr["alive"][:, sel], model.replace("_", " "), color)
                # One episode as well: the median hides the spikes of single steps.
                ax.plot(t, np.where(tr["alive"][:, sel[0]], tr["vz"][:, sel[0]], np.nan), color=color, lw=0.6,
                        alpha=0.7)
        ax.axhline(vz_ref, color="k", ls=":", lw=1)
        ax.set_ylabel(f"v_z [m/s]\n{width * 1000:.0f} mm")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"v_z(t) at v_z_ref = {vz_ref} m/s (median, quartiles, and one episode)")
    axes[-1].set_xlabel("time [s]")
    return save(fig, path)


def plot_torques(rows: list[dict], widths, path: Path) -> Path:
    from kleiyn_newton import robot  # noqa: PLC0415
    plt = pyplot()
    fig, axes = plt.subplots(1, len(widths), figsize=(3.6 * len(widths), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    kinds = ("collar", "hip", "knee", "waist")
    for ax, width in zip(axes, widths):
        for m, model in enumerate(MODELS):
            sel = [r for r in rows if r["model"] == model and r["wall_width_m"] == width]
            means = [np.mean([r["torque_mean"][j] for r in sel for j in robot.JOINT_NAMES if j.endswith(kind)])
                     for kind in kinds]
            ax.bar(np.arange(len(kinds)) + (m - 0.5) * 0.38, means, 0.38, label=model.replace("_", " "))
        ax.set_xticks(np.arange(len(kinds)), kinds)
        ax.set_title(f"wall {width * 1000:.0f} mm", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("mean |tau| [N m] (joints of a kind, all speeds)")
    axes[0].legend(fontsize=8)
    return save(fig, path)


def markdown(rows: list[dict], widths, speeds) -> str:
    out = ["| wall [mm] | v_z_ref [m/s] | score, waist | score, no waist | success, waist | success, no waist | "
           "v_z spike [m/s], waist | v_z spike [m/s], no waist |",
           "|---|---|---|---|---|---|---|---|"]
    for width in widths:
        for vz in speeds:
            r = {m: next(x for x in rows if x["model"] == m and x["wall_width_m"] == width and x["vz_ref_mps"] == vz)
                 for m in MODELS}
            out.append(f"| {width * 1000:.0f} | {vz:.1f} | {r['waist']['tracking_score']:.3f} | "
                       f"{r['no_waist']['tracking_score']:.3f} | {r['waist']['climb_success_rate']:.2f} | "
                       f"{r['no_waist']['climb_success_rate']:.2f} | "
                       f"{format_or_dash(r['waist'].get('vz_spike_mps'))} | "
                       f"{format_or_dash(r['no_waist'].get('vz_spike_mps'))} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_args(args)
    check_wall_args(args)
    if args.vz_trace not in args.vz:
        raise UserError(f"--vz-trace {args.vz_trace} is not one of --vz {args.vz}")
    device = load_stack(args.device)
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415

    ckpts = {"waist": tr.find_checkpoint(args.waist), "no_waist": tr.find_checkpoint(args.no_waist)}
    rows, traces = evaluate(ckpts, args, device)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_tracking(rows, args.wall_width, args.vz, out / "waist_tracking.png"),
            plot_vz(traces, args.wall_width, args.vz_trace, out / "waist_vz.png"),
            plot_torques(rows, args.wall_width, out / "waist_torques.png")]
    ev.write_json(out / "waist.json", {"checkpoints": {k: str(v) for k, v in ckpts.items()},
                                       "episodes_per_condition": args.num_envs, "duration_s": args.duration,
                                       "device": device, "roughness_m": args.roughness,
                                       "stochastic": args.stochastic,
                                       "terrain": "boxes" if args.boxes else "meshes", "wall_seeds": args.wall_seeds,
                                       "first_wall_seed": args.first_wall_seed, "rows": rows})
    print(markdown(rows, args.wall_width, args.vz))
    print(PAPER)
    print("wrote " + ", ".join(str(f) for f in figs) + f", {out / 'waist.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
