"""Walking (paper, "Locomotion"): the walking policy, trained with the same robot and setup as climbing, follows
forward speed commands on flat ground and goes up and down stairs (the real robot walked outdoors over ~150 mm
steps). On flat ground: the mean forward speed and the velocity-tracking error per commanded v_x; on stairs: the
risers crossed and the share of episodes over 3 of them without a fall, up (from a pit) and down (from a plateau).

    python -m kleiyn_newton.analysis.walk --checkpoint checkpoints/walk/RUN

Writes into --out (default docs/): walk_tracking.png, walk_stairs.png, walk.json, and prints the table (Markdown).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton import terrain as T
from kleiyn_newton.cli import (
    ArgumentParser, add_evaluation_args, check_evaluation_args, check_within, load_stack, run_main,
)
from kleiyn_newton.plotting import band, pyplot, save

PAPER = "paper: walked outdoors over ~150 mm steps and slippery stones (no numbers given)"
STAIRS = ("stairs_up", "stairs_down")


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.walk", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint (or run directory) of the walking policy")
    p.add_argument("--vx", type=float, nargs="+", default=[0.25, 0.5, 0.75, 1.0],
                   help="flat ground: commanded forward speeds [m/s] (default: 0.25 0.5 0.75 1.0)")
    p.add_argument("--stairs-vx", type=float, nargs="+", default=[0.5, 1.0],
                   help="stairs: commanded forward speeds [m/s] (default: 0.5 1.0)")
    p.add_argument("--step-height", type=float, default=0.15, help="stairs: riser height [m] (default: 0.15)")
    add_evaluation_args(p, 8.0)
    return p


def evaluate(ckpt: Path, args, device: str) -> tuple[list[dict], dict]:
    """One row per (ground, commanded speed) and the traces behind them, keyed by ground."""
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR  # noqa: PLC0415

    train_env, train_cfg = tr.load_task_config(ckpt, "walk")
    rows, traces = [], {}
    for ground, speeds in (("flat", args.vx), *((s, args.stairs_vx) for s in STAIRS)):
        env, _, trace, command = ev.walk_condition(
            ckpt, train_env, train_cfg, speeds, num_envs=args.num_envs, duration=args.duration, device=device,
            seed=args.seed, ground=ground, step_height=args.step_height, stochastic=args.stochastic,
            cache=CACHE_DIR)
        for k, vx in enumerate(speeds):
            sel = ev.speed_worlds(k, args.num_envs)
            row = {"ground": ground, "vx_ref_mps": vx, **ev.walk_metrics(trace, sel, command)}
            if ground != "flat":
                row |= ev.stairs_metrics(trace, sel, args.step_height, up=ground == "stairs_up")
            rows.append(row)
        traces[ground] = trace
        del env
    return rows, traces


def plot_tracking(rows: list[dict], path: Path) -> Path:
    """On flat ground: the mean forward speed against the command, and the mean velocity-tracking error."""
    plt = pyplot()
    flat = [r for r in rows if r["ground"] == "flat"]
    ref = np.array([r["vx_ref_mps"] for r in flat])
    fig, (ax_v, ax_e) = plt.subplots(1, 2, figsize=(9, 3.8))
    ax_v.plot(ref, [r["mean_forward_speed_mps"] for r in flat], "o-", label="mean v_x")
    lim = [0.0, max(1.0, ref.max()) * 1.1]
    ax_v.plot(lim, lim, "k:", lw=1, label="perfect tracking")
    ax_v.set_ylabel("actual v_x [m/s]")
    ax_v.legend(fontsize=8)
    ax_e.bar(ref, [r["velocity_tracking_error_mps"] for r in flat], width=0.6 * np.min(np.diff(ref), initial=0.4))
    ax_e.set_ylabel("mean |v_xy - command| [m/s]")
    for ax in (ax_v, ax_e):
        ax.set_xlabel("commanded v_x [m/s]")
        ax.grid(alpha=0.3)
    fig.suptitle("flat ground", fontsize=10)
    return save(fig, path)


def plot_stairs(traces: dict, speeds: list[float], num_envs: int, step: float, path: Path) -> Path:
    """The waist's height over its start, z(t) - z(0), in risers, up and down the stairs, per commanded speed
    (the worlds of each: evaluation.speed_worlds)."""
    from kleiyn_newton.evaluation import STAIRS_SUCCESS_STEPS, speed_worlds  # noqa: PLC0415

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for ground, cmap in zip(STAIRS, ("Greens", "Reds")):
        tr = traces[ground]
        t = (np.arange(tr["z"].shape[0]) + 1) * tr["dt"]
        rise = (tr["z"] - tr["z0"]) / step
        for k, vx in enumerate(speeds):  # darker: faster
            sel = speed_worlds(k, num_envs)
            color = plt.get_cmap(cmap)(0.5 + 0.4 * k / max(1, len(speeds) - 1))
            band(ax, t, rise[:, sel], tr["alive"][:, sel], f"{ground.replace('_', ' ')}, {vx:.2f} m/s", color)
    for sign in (1, -1):  # where an episode counts as over the stairs
        ax.axhline(sign * STAIRS_SUCCESS_STEPS, color="k", ls=":", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"waist height over its start [risers of {step * 1000:.0f} mm]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save(fig, path)


def markdown(rows: list[dict]) -> str:
    out = ["| ground | v_x_ref [m/s] | mean v_x [m/s] | tracking error [m/s] | falls | risers crossed | over the stairs |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        stairs = (f"{r['steps_crossed']:.1f} | {r['stairs_success_rate']:.2f}" if "steps_crossed" in r else "- | -")
        out.append(f"| {r['ground']} | {r['vx_ref_mps']:.2f} | {r['mean_forward_speed_mps']:.3f} | "
                   f"{r['velocity_tracking_error_mps']:.3f} | {r['falls']}/{r['episodes']} | {stairs} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_args(args)
    check_within("--step-height", args.step_height, T.EVAL_STEP_RANGE, "the stairs terrain")
    device = load_stack(args.device)
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415

    ckpt = tr.find_checkpoint(args.checkpoint)
    rows, traces = evaluate(ckpt, args, device)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_tracking(rows, out / "walk_tracking.png"),
            plot_stairs(traces, args.stairs_vx, args.num_envs, args.step_height, out / "walk_stairs.png")]
    ev.write_json(out / "walk.json", {"checkpoint": str(ckpt), "episodes_per_condition": args.num_envs,
                                      "duration_s": args.duration, "device": device,
                                      "stochastic": args.stochastic, "rows": rows})
    print(markdown(rows))
    print(PAPER)
    print("wrote " + ", ".join(str(f) for f in figs) + f", {out / 'walk.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
