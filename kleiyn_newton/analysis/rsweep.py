"""CGCL r ablation (paper: fixed junction radius r in {0.30, 0.28, 0.26, 0.24, 0.22} against the full curriculum,
20,000 iterations each; 0.30-0.26 learn to climb, 0.24 and below do not: a threshold near r = 0.25 m).

Training, the same seed and iteration budget for every run (scripts/rsweep_train.sh does it):
    python train.py --task climb --fixed-r 0.26 --run-name r0.26 --max-iterations N   (and the others)
    python train.py --task climb --run-name cgcl --max-iterations N
Evaluation: every policy on a 0.90 m chimney with sharp corners at v_z_ref = 0.5 m/s for 10 s:
    python -m kleiyn_newton.analysis.rsweep --run r0.30=logs/climb/r0.30 ... --run cgcl=logs/climb/cgcl

Writes into --out (default docs/): rsweep_z.png (z(t) per run), rsweep.json, and prints the table (Markdown):
success rate, height reached, and the integral of squared velocity error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.cli import (
    ArgumentParser, UserError, add_evaluation_args, add_wall_args, check_evaluation_args, check_wall_args, load_stack,
    run_main,
)

PAPER = {0.30: "climbs", 0.28: "climbs", 0.26: "climbs", 0.24: "does not climb", 0.22: "does not climb",
         "cgcl": "climbs"}


def parse_run(text: str) -> tuple[str, str]:
    label, sep, path = text.partition("=")
    if not sep or not label or not path:
        raise UserError(f"bad --run {text!r}: expected LABEL=PATH, e.g. r0.26=logs/climb/r0.26")
    return label, path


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
    runs = [parse_run(r) for r in args.run]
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
    fig = ev.plot_climb(groups, out / "rsweep_z.png")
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
    print(f"wrote {fig}, {out / 'rsweep.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
