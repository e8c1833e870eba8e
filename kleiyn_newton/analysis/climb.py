"""The climbing policy's evaluation (issue "Learn to climb"; paper: climbs 750, 900 and 1100 mm chimneys in
simulation at v_z_ref = 0.5 m/s, 750 mm only thanks to the waist; the real robot 150-170 mm/s on 800-1000 mm).
Every wall width at 0.5 m/s, and the 0.90 m wall at every commanded speed, from the standing start on the floor with
sharp corners (r = 0), foot friction and masses randomised as in training, no pushes; once with smooth walls and
once with the last training level's roughness (as meshes; --boxes: as the training's boxes, whose wall tiles carry
the roughness as steps); --wall-seeds K shares each condition's episodes between K rough chimneys of other seeds.

    python -m kleiyn_newton.analysis.climb --checkpoint checkpoints/climb/RUN

Per condition: success rate (waist at 3 m), time to 3 m, mean climbing speed, the paper's tracking score (and that of
the episodes that did not fall: one fall from high up can outweigh the rest), falls.
Writes into --out (default docs/): climb_widths.png (success and speed per width), climb_zt.png (z(t) and v_z(t) per
width at 0.5 m/s), climb_speeds.png (z(t) and v_z(t) on the 0.90 m wall per speed), climb.json, and prints the table
(Markdown) and whether the issue's target holds (0.90 m at 0.5 m/s: >= 90 % success, >= 0.3 m/s).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton import terrain as T
from kleiyn_newton.analysis import format_or_dash
from kleiyn_newton.cli import (
    ArgumentParser, UserError, add_env_overrides_arg, add_evaluation_args, add_wall_args, check_env_overrides,
    check_evaluation_args, check_wall_args, check_within, load_stack, run_main,
)
from kleiyn_newton.plotting import pyplot, save

PAPER = ("paper (simulation): climbs 750, 900 and 1100 mm at v_z_ref 0.5 m/s, 750 mm only with the waist; "
         "real robot: 800-1000 mm at 150-170 mm/s")
TARGET = {"wall_width_m": 0.90, "vz_ref_mps": 0.5, "success_rate": 0.9, "mean_climb_speed_mps": 0.3}


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.climb", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint (or run directory) of the climbing policy")
    p.add_argument("--wall-width", type=float, nargs="+", default=list(T.EVAL_WIDTHS), metavar="W",
                   help=f"chimney widths [m] at --vz-all (default: {' '.join(f'{w:.2f}' for w in T.EVAL_WIDTHS)})")
    p.add_argument("--vz-all", type=float, default=0.5, help="the speed every width climbs at (default: 0.5)")
    p.add_argument("--speed-wall", type=float, default=0.90, help="the width every --vz climbs (default: 0.90)")
    p.add_argument("--vz", type=float, nargs="+", default=[0.2, 0.3, 0.4, 0.5],
                   help="commanded speeds on --speed-wall [m/s] (default: 0.2 0.3 0.4 0.5)")
    add_wall_args(p, several_roughness=True)
    add_env_overrides_arg(p, "e.g. \"env.randomization.foot_friction=(0.7,0.95)\" for a run trained on other "
                             "friction")
    add_evaluation_args(p, 10.0)
    return p


def conditions(args) -> list[tuple[float, list[float]]]:
    """(width, speeds) per chimney to build: every width at --vz-all, and --speed-wall at every --vz as well."""
    out = []
    for w in sorted(set(args.wall_width) | {args.speed_wall}):
        speeds = set(args.vz) if abs(w - args.speed_wall) < 1e-9 else set()
        if any(abs(w - x) < 1e-9 for x in args.wall_width):
            speeds.add(args.vz_all)
        out.append((w, sorted(speeds)))
    return out


def evaluate(ckpt: Path, args, device: str) -> tuple[list[dict], dict]:
    """One row per (roughness, width, speed) and the traces behind them, keyed by (roughness, width)."""
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR  # noqa: PLC0415

    train_env, train_cfg = tr.load_task_config(ckpt, "climb")
    tr.apply_overrides(train_env, train_cfg, args.set)
    roughness = args.roughness if args.roughness is not None else [0.0, T.eval_cells()[0].roughness]
    rows, traces = [], {}
    for rough in roughness:
        for width, speeds in conditions(args):
            env, _, trace = ev.climb_condition(
                ckpt, train_env, train_cfg, width, speeds, num_envs=args.num_envs, duration=args.duration,
                device=device, seed=args.seed, roughness=rough, boxes=args.boxes, wall_seeds=args.wall_seeds,
                first_wall_seed=args.first_wall_seed, stochastic=args.stochastic, cache=CACHE_DIR)
            for k, vz in enumerate(speeds):
                sel = ev.speed_worlds(k, args.num_envs)
                chimney = env.table.column[trace["cell0"][sel]]  # chimney c has seed S + c
                per_seed = [ev.climb_metrics(trace, sel[chimney == c]) for c in range(args.wall_seeds)]
                rows.append({"roughness_m": rough, "wall_width_m": width, "vz_ref_mps": vz,
                             **ev.climb_metrics(trace, sel),
                             "success_per_wall_seed": [m["success_rate"] for m in per_seed],
                             "highest_waist_per_wall_seed_m": [m["max_height_m"] for m in per_seed]})
            traces[(rough, width)] = (trace, speeds)
            del env
    return rows, traces


def plot_widths(rows: list[dict], vz: float, path: Path) -> Path:
    plt = pyplot()
    fig, (ax_s, ax_v) = plt.subplots(1, 2, figsize=(10, 3.8))
    for rough in sorted({r["roughness_m"] for r in rows}):
        sel = sorted((r for r in rows if r["roughness_m"] == rough and r["vz_ref_mps"] == vz),
                     key=lambda r: r["wall_width_m"])
        w = [1000 * r["wall_width_m"] for r in sel]
        label = f"roughness {1000 * rough:.0f} mm"
        ax_s.plot(w, [r["success_rate"] for r in sel], "o-", label=label)
        ax_v.plot(w, [np.nan if r["mean_climb_speed_mps"] is None else r["mean_climb_speed_mps"] for r in sel], "o-",
                  label=label)  # no point where no episode climbed
    ax_s.axhline(TARGET["success_rate"], color="k", ls=":", lw=1)
    ax_v.axhline(TARGET["mean_climb_speed_mps"], color="k", ls=":", lw=1)
    ax_v.axhline(vz, color="tab:gray", ls="--", lw=1, label=f"commanded {vz} m/s")
    ax_s.set_ylabel("success rate (waist at 3 m)")
    ax_s.set_ylim(-0.05, 1.05)
    ax_v.set_ylabel("mean climbing speed [m/s]")
    for ax in (ax_s, ax_v):
        ax.set_xlabel("wall width [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"v_z_ref = {vz} m/s, from the standing start", fontsize=10)
    return save(fig, path)


def trace_groups(traces: dict, rough: float, pick, num_envs: int) -> list:
    """evaluation.plot_climb's groups for the conditions ``pick(width, vz)`` selects at roughness ``rough``."""
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415

    groups = []
    for (r, width), (trace, speeds) in sorted(traces.items()):
        for k, vz in enumerate(speeds):
            if r == rough and pick(width, vz):
                groups.append((f"w {width:.2f} m, v_z {vz:.2f} m/s", trace, ev.speed_worlds(k, num_envs), vz))
    return groups


def markdown(rows: list[dict]) -> str:
    seeds = max(len(r.get("success_per_wall_seed", [])) for r in rows) > 1  # --wall-seeds: each seed's share too
    out = ["| roughness [mm] | wall [mm] | v_z_ref [m/s] | success | time to 3 m [s] | climbing speed [m/s] | "
           "tracking score (without falls) | falls | highest waist of the falls [m] |"
           + (" success per wall seed |" if seeds else ""),
           "|---|---|---|---|---|---|---|---|---|" + ("---|" if seeds else "")]
    for r in rows:
        out.append(f"| {1000 * r['roughness_m']:.0f} | {1000 * r['wall_width_m']:.0f} | {r['vz_ref_mps']:.1f} | "
                   f"{r['success_rate']:.2f} | {format_or_dash(r['time_to_3m_s'], '.2f')} | "
                   f"{format_or_dash(r['mean_climb_speed_mps'], '.3f')} | "
                   f"{format_or_dash(r['tracking_score'])} ({format_or_dash(r.get('tracking_score_without_falls'))}) | "
                   f"{r['falls']}/{r['episodes']} | "
                   f"{format_or_dash(r['fall_height_m'], '.2f')} |"
                   + (" " + " / ".join(f"{x:.2f}" for x in r["success_per_wall_seed"]) + " |" if seeds else ""))
    return "\n".join(out)


def target_line(rows: list[dict]) -> str:
    """Whether the issue's target holds on every roughness evaluated."""
    sel = [r for r in rows if abs(r["wall_width_m"] - TARGET["wall_width_m"]) < 1e-9
           and abs(r["vz_ref_mps"] - TARGET["vz_ref_mps"]) < 1e-9]
    if not sel:
        return "target (0.90 m at 0.5 m/s) not evaluated"
    ok = all(r["success_rate"] >= TARGET["success_rate"]
             and (r["mean_climb_speed_mps"] or 0.0) >= TARGET["mean_climb_speed_mps"] for r in sel)
    got = "; ".join(f"roughness {1000 * r['roughness_m']:.0f} mm: success {r['success_rate']:.2f}, "
                    f"climbing speed {format_or_dash(r['mean_climb_speed_mps'], '.3f')} m/s" for r in sel)
    return f"target (0.90 m at 0.5 m/s: >= 90 % success, >= 0.3 m/s) {'holds' if ok else 'not reached'}: {got}"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    check_evaluation_args(args)
    check_within("--speed-wall", args.speed_wall, T.EVAL_WIDTH_RANGE, "the chimney terrain")
    check_env_overrides(args.set)
    check_wall_args(args)
    device = load_stack(args.device)
    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415

    ckpt = tr.find_checkpoint(args.checkpoint)
    rows, traces = evaluate(ckpt, args, device)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rough = max(r["roughness_m"] for r in rows)  # the traces shown: the rougher walls, as trained
    figs = [plot_widths(rows, args.vz_all, out / "climb_widths.png"),
            ev.plot_climb(trace_groups(traces, rough, lambda w, vz: vz == args.vz_all, args.num_envs),
                          out / "climb_zt.png"),
            ev.plot_climb(trace_groups(traces, rough, lambda w, vz: abs(w - args.speed_wall) < 1e-9, args.num_envs),
                          out / "climb_speeds.png")]
    ev.write_json(out / "climb.json", {"checkpoint": str(ckpt), "episodes_per_condition": args.num_envs,
                                       "duration_s": args.duration, "device": device, "overrides": args.set,
                                       "stochastic": args.stochastic,
                                       "terrain": "boxes" if args.boxes else "meshes",
                                       "wall_seeds": args.wall_seeds, "first_wall_seed": args.first_wall_seed,
                                       "rows": rows})
    print(markdown(rows))
    print(PAPER)
    print(target_line(rows))
    print("wrote " + ", ".join(str(f) for f in figs) + f", {out / 'climb.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
