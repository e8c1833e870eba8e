"""CGCL r ablation (paper: fixed junction radius r in {0.30, 0.28, 0.26, 0.24, 0.22} against the full curriculum,
20,000 iterations each; 0.30-0.26 learn to climb, 0.24 and below do not: a threshold near r = 0.25 m).

Training, the same seed and iteration budget for every run (scripts/rsweep_train.sh does it):
    python train.py --task climb --fixed-r 0.26 --run-name r0.26 --max-iterations N   (and the others)
    python train.py --task climb --run-name cgcl --max-iterations N
Evaluation: every policy on a 0.90 m chimney with sharp corners at v_z_ref = 0.5 m/s for 10 s:
    python -m kleiyn_newton.analysis.rsweep --run r0.30=logs/climb/r0.30 ... --run cgcl=logs/climb/cgcl

Writes into --out (default docs/): rsweep_z.png (z(t) per run), rsweep_r.png (with a fixed-r run: height reached and
the integral of squared velocity error against r, the CGCL runs as lines, the paper's threshold marked), rsweep.json,
and prints the table (Markdown): success rate, height reached, and the integral of squared velocity error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.cli import (
    ArgumentParser, add_evaluation_args, add_wall_args, check_evaluation_args, check_wall_args, load_stack,
    parse_labelled_path, run_main,
)
from kleiyn_newton.plotting import pyplot, save

PAPER = {0.30: "climbs", 0.28: "climbs", 0.26: "climbs", 0.24: "does not climb", 0.22: "does not climb",
         "cgcl": "climbs"}
PAPER_THRESHOLD_M = 0.25  # between its lowest r that climbs and its highest that does not


def radius_series(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray, list[tuple[str, float]]]:
    """``key`` of the fixed-r rows against their r (sorted by r), and (label, value) of the CGCL rows."""
    fixed = sorted((r["fixed_radius"], r[key]) for r in rows if r["fixed_radius"] is not None)
    radii = np.array([f[0] for f in fixed], dtype=float)
    values = np.array([f[1] for f in fixed], dtype=float)
    return radii, values, [(r["label"], r[key]) for r in rows if r["fixed_radius"] is None]


def plot_against_radius(rows: list[dict], path: Path, title: str | None = None) -> Path:
    """The sweep at a glance: per panel a measure against the fixed r (runs of one r as points one above the other),
    the CGCL runs as horizontal lines, and the side of the paper's threshold where it does not climb shaded."""
    if not any(r["fixed_radius"] is not None for r in rows):
        raise ValueError("plot_against_radius needs a fixed-r run")
    plt = pyplot()
    panels = (("max_height_m", "highest waist within the episode [m]"),
              ("velocity_error_integral", "int (v_z - v_z_ref)^2 dt [m^2/s]"))
    fig, axes = plt.subplots(1, len(panels), figsize=(10, 4))
    for ax, (key, ylabel) in zip(axes, panels):
        radii, values, cgcl = radius_series(rows, key)
        ax.plot(radii, values, "o-", color="C0", label="fixed r")
        for i, (label, value) in enumerate(cgcl):
            ax.axhline(value, color=f"C{i + 1}", linestyle="--", label=label)
        lo, hi = min(radii.min(), 0.22) - 0.01, max(radii.max(), 0.30) + 0.01
        ax.axvspan(lo, PAPER_THRESHOLD_M, color="0.85", zorder=0, label="paper: does not climb")
        ax.axvline(PAPER_THRESHOLD_M, color="0.5", linewidth=0.8)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("fixed junction radius r [m]")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    return save(fig, path)


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.rsweep", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", action="append", required=True, metavar="LABEL=PATH",
                   help="a policy: label and checkpoint or run directory (repeat)")
    p.add_argument("--wall-width", type=float, default=0.90)
    p.add_argument("--vz", type=float, default=0.5)
    add_wall_args(p)
    add_evaluation_args(p, 10.0)
    args = p.parse_args(argv)
    check_evaluation_args(args)
    check_wall_args(args)
    runs = [parse_labelled_path("--run", r, "r0.26=logs/climb/r0.26") for r in args.run]
    device = load_stack(args.device)
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR  # noqa: PLC0415

    rows, groups = [], []
    all_rows = np.arange(args.num_envs)
    for label, path in runs:
        ckpt = tr.find_checkpoint(path)
        train_env, train_cfg = tr.load_config(ckpt.parent)
        _, _, trace = ev.climb_condition(ckpt, train_env, train_cfg, args.wall_width, [args.vz],
                                         num_envs=args.num_envs, duration=args.duration, device=device,
                                         seed=args.seed, cache=CACHE_DIR, roughness=args.roughness,
                                         boxes=args.boxes, wall_seeds=args.wall_seeds,
                                         first_wall_seed=args.first_wall_seed, stochastic=args.stochastic)
        m = ev.climb_metrics(trace, all_rows)
        rows.append({"label": label, "checkpoint": str(ckpt), "fixed_radius": train_env.fixed_radius,
                     "iterations": int(tr.read_checkpoint(ckpt).get("iter", 0)) + 1,
                     "velocity_error_integral": ev.velocity_error_integral(trace, all_rows, args.vz), **m})
        groups.append((label, trace, all_rows, args.vz))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figs = [ev.plot_climb(groups, out / "rsweep_z.png")]
    if any(r["fixed_radius"] is not None for r in rows):
        figs.append(plot_against_radius(rows, out / "rsweep_r.png", f"{args.wall_width:.2f} m chimney, v_z_ref "
                                        f"{args.vz} m/s, {args.duration:g} s, {args.num_envs} episodes, "
                                        f"{'sampled' if args.stochastic else 'mean'} actions"))
    ev.write_json(out / "rsweep.json", {"wall_width_m": args.wall_width, "vz_ref_mps": args.vz,
                                        "duration_s": args.duration, "device": device, "roughness_m": args.roughness,
                                        "stochastic": args.stochastic,
                                        "terrain": "boxes" if args.boxes else "meshes",
                                        "wall_seeds": args.wall_seeds, "first_wall_seed": args.first_wall_seed,
                                        "rows": rows})
    print("| run | fixed r [m] | iterations | success | max height [m] | int (v_z - v_ref)^2 dt | paper |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        radius = r["fixed_radius"]
        paper = PAPER.get(round(radius, 2) if radius is not None else "cgcl", "-")
        print(f"| {r['label']} | {'CGCL' if radius is None else f'{radius:.2f}'} | {r['iterations']} | "
              f"{r['success_rate']:.2f} | {r['max_height_m']:.2f} | {r['velocity_error_integral']:.3f} | {paper} |")
    print(f"wrote {', '.join(map(str, figs))}, {out / 'rsweep.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
