#!/usr/bin/env python3
"""Evaluate a trained KLEIYN policy: ``python play.py --checkpoint logs/climb/RUN`` (a run directory picks its
latest checkpoint).

Climbing: one chimney per --wall-width (by default sharp corners, r = 0, and the last training level's roughness;
--radius 0.3 --roughness 0 is the curriculum's first level), every --vz commanded in parallel, --num-envs episodes
per condition, foot friction and masses randomised as in training (no pushes or external wrench unless
--disturbances; the chimney as the training's boxes with --boxes; --wall-seeds K chimneys of their own roughness
each). Walking: forward speed commands --vx on --ground flat, or on stairs of --step-height risers (stairs_up: from
a pit, climbing out; stairs_down: from a plateau, descending), where an episode that crosses 3 risers without
falling counts as over the stairs.

Writes into --out (default RUN/play/DATE_TIME): metrics.json (also --metrics-json PATH), plots (climb.png: z(t)
and v_z(t); walk.png: commanded vs actual v_x, and z(t) on stairs), rollout.usda (a USD animation of one episode; any USD viewer
opens it: usdview, Omniverse, Blender), and with --video rollout.mp4 (headless OpenGL: needs pyglet, imageio-ffmpeg
and an EGL driver, present on the GPU machine, not on a plain CPU box: there the video is skipped with a note).
The policy acts by its mean unless --stochastic (actions sampled from its distribution, as in training).
--export onnx|jit writes the actor with its observation normaliser (policy.onnx: one file, dynamic batch).
Task, robot variant and everything else come from the run's config.json unless given here.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from kleiyn_newton import terrain as T
from kleiyn_newton.cli import (
    ArgumentParser, UserError, add_env_overrides_arg, add_stochastic_arg, add_wall_args, check_braced_share,
    check_env_overrides, check_wall_args, check_within, load_stack, run_main,
)


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="play.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint file, or run directory (latest checkpoint)")
    p.add_argument("--task", choices=["climb", "walk"], default=None, help="default: the run's task")
    p.add_argument("--wall-width", type=float, nargs="+", default=None, metavar="W",
                   help="climb: chimney widths [m] (default: 0.90)")
    p.add_argument("--wall-length", type=float, default=None, help="climb: wall length [m] (default: 3.5)")
    p.add_argument("--radius", type=float, default=0.0,
                   help="climb: horizontal radius of the wall-floor arc [m] (default: 0, sharp corners; 0.3: the "
                        "curriculum's first level)")
    p.add_argument("--vz", type=float, nargs="+", default=None, help="climb: commanded v_z [m/s] (default: 0.5)")
    p.add_argument("--vx", type=float, nargs="+", default=None, help="walk: commanded v_x [m/s] (default: 0.5 1.0)")
    p.add_argument("--ground", choices=["flat", "stairs_up", "stairs_down"], default="flat",
                   help="walk: the ground (default: flat)")
    p.add_argument("--step-height", type=float, default=0.15,
                   help="walk: riser height of --ground stairs_* [m] (default: 0.15, the paper's outdoor steps)")
    p.add_argument("--duration", type=float, default=None, help="seconds per episode (default: climb 10, walk 8)")
    p.add_argument("--num-envs", type=int, default=16, help="episodes per condition (default: 16)")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if available, else cpu)")
    p.add_argument("--no-waist", action="store_true", default=None, help="default: the run's robot variant")
    p.add_argument("--disturbances", action="store_true", help="keep training's pushes and external wrench")
    add_wall_args(p, prefix="climb: ")  # --roughness, --boxes, --wall-seeds, --first-wall-seed
    add_stochastic_arg(p)
    p.add_argument("--braced-starts", type=float, default=0.0, metavar="SHARE",
                   help="climb: share of episodes that start braced on the walls (default 0: standing on the floor, "
                        "the paper's start, also for a policy trained with braced starts)")
    p.add_argument("--seed", type=int, default=1, help="random seed of the evaluation (default: 1)")
    p.add_argument("--out", default=None, help="output directory (default: RUN/play/DATE_TIME)")
    p.add_argument("--metrics-json", default=None, metavar="PATH", help="also write the metrics to this file")
    p.add_argument("--no-record", action="store_true", help="skip the USD recording")
    p.add_argument("--video", action="store_true", help="also render rollout.mp4 (needs headless OpenGL)")
    p.add_argument("--export", choices=["onnx", "jit"], default=None, help="export the actor")
    add_env_overrides_arg(p, "e.g. env.sim.iterations=10, env.randomization.foot_friction=(0.6,0.6); the "
                             "evaluation's own terrain, commands, duration and disturbances still apply")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.num_envs < 1:
        raise UserError(f"--num-envs must be a positive number of episodes, got {args.num_envs}")
    if args.duration is not None and args.duration <= 0:
        raise UserError(f"--duration must be positive, got {args.duration}")
    check_wall_args(args)  # --wall-width, --roughness, --wall-seeds
    check_within("--radius", args.radius, T.EVAL_RADIUS_RANGE, "the chimney terrain")
    check_within("--step-height", args.step_height, T.EVAL_STEP_RANGE, "the stairs terrain")
    check_braced_share(args.braced_starts)
    if any(item.split("=")[0] == "env.braced_start_share" for item in args.set):
        raise UserError("play.py takes the share of braced starts as --braced-starts SHARE, not --set")
    device = load_stack(args.device)
    import numpy as np  # noqa: PLC0415

    from kleiyn_newton import evaluation as ev  # noqa: PLC0415
    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.env import CACHE_DIR, KleiynEnv  # noqa: PLC0415

    ckpt = tr.find_checkpoint(args.checkpoint)
    tr.read_checkpoint(ckpt)  # a damaged file fails here, before any world is built
    train_env, train_cfg = tr.load_config(ckpt.parent)
    task = args.task or train_env.task
    if task != train_env.task:
        raise UserError(f"checkpoint {ckpt} is a {train_env.task!r} policy, not {task!r}")
    if task != "climb" and (args.boxes or args.wall_seeds != 1 or args.first_wall_seed != 0):
        raise UserError("--boxes, --wall-seeds and --first-wall-seed are the climbing evaluation's (its chimneys)")
    if task == "climb" and args.ground != "flat":
        raise UserError("--ground is the walking evaluation's; a climbing policy is evaluated in chimneys")
    if args.no_waist is not None:
        train_env.waist = not args.no_waist
    check_env_overrides(args.set)
    tr.apply_overrides(train_env, train_cfg, args.set)
    out = Path(args.out) if args.out else ckpt.parent / "play" / time.strftime("%Y-%m-%d_%H-%M-%S")
    if out.exists() and any(out.iterdir()):
        raise UserError(f"output directory {out} is not empty: pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    duration = args.duration or (10.0 if task == "climb" else 8.0)
    steps = round(duration / train_env.sim.control_dt)
    results, groups, loads = [], [], []
    runner = record_cfg = None
    if task == "climb":
        widths, speeds = args.wall_width or [0.90], args.vz or [0.5]
        conditions = [(w, speeds) for w in widths]
    else:
        speeds = args.vx or [0.5, 1.0]
        conditions = [(None, speeds)]
    for width, values in conditions:
        if task == "climb":
            env, runner, trace = ev.climb_condition(
                ckpt, train_env, train_cfg, width, values, num_envs=args.num_envs, duration=duration, device=device,
                seed=args.seed, wall_length=args.wall_length, radius=args.radius, roughness=args.roughness,
                disturbances=args.disturbances, braced_starts=args.braced_starts, boxes=args.boxes,
                stochastic=args.stochastic, torques=True, wall_seeds=args.wall_seeds,
                first_wall_seed=args.first_wall_seed, cache=CACHE_DIR)
        else:
            env, runner, trace, full_cmd = ev.walk_condition(
                ckpt, train_env, train_cfg, values, num_envs=args.num_envs, duration=duration, device=device,
                seed=args.seed, ground=args.ground, step_height=args.step_height, disturbances=args.disturbances,
                stochastic=args.stochastic, torques=True, cache=CACHE_DIR)
        for k, v in enumerate(values):
            rows = ev.speed_worlds(k, args.num_envs)
            if task == "climb":
                metrics = ev.climb_metrics(trace, rows)
                cond = {"task": task, "wall_width_m": width, "radius_m": args.radius, "vz_ref_mps": v,
                        "duration_s": duration}
                groups.append((f"w {width:.2f} m, v_z {v:.2f} m/s", trace, rows, v))
            else:
                metrics = ev.walk_metrics(trace, rows, full_cmd)
                if args.ground != "flat":
                    metrics |= ev.stairs_metrics(trace, rows, args.step_height, up=args.ground == "stairs_up")
                cond = {"task": task, "ground": args.ground, "vx_ref_mps": v, "duration_s": duration}
                groups.append((f"v_x {v:.2f} m/s", trace, rows, full_cmd))
            load = ev.joint_load(trace, rows)
            results.append({**cond, **metrics, "hardest_joint": max(load, key=lambda j: load[j]["mean_over_rated"])})
            loads.append(load)
        if record_cfg is None:
            record_cfg = env.cfg
    # -- outputs --
    if task == "climb":
        plot = ev.plot_climb(groups, out / "climb.png")
    else:
        plot = ev.plot_walk(groups, out / "walk.png", heights=args.ground != "flat")
    with_load = [{**r, "joint_load": load} for r, load in zip(results, loads)]
    ev.write_json(out / "metrics.json", with_load)
    if args.metrics_json:
        ev.write_json(Path(args.metrics_json), with_load)
    _print_table(results)
    for (label, *_), r, load in zip(groups, results, loads):
        j = load[r["hardest_joint"]]
        print(f"{label}: hardest-working motor {r['hardest_joint']}, mean |tau| {j['mean_nm']:.1f} N m = "
              f"{j['mean_over_rated']:.2f} x rated, {100 * j['share_at_peak']:.0f} % of steps at 95 % of peak "
              "(every joint: metrics.json)")
    print(f"plots: {plot}")
    print(f"metrics: {out / 'metrics.json'}")
    if not args.no_record or args.video:
        rec_cfg = dataclasses.replace(record_cfg, num_envs=1)
        env = KleiynEnv(rec_cfg, device)
        _, policy = ev.load_policy(ckpt, env, train_cfg, args.stochastic)
        first = conditions[0][1][0]
        ev.set_commands(env, np.array([[first]] if task == "climb" else [[first, 0.0, 0.0]], dtype=np.float32))
        if not args.no_record:
            recorder = ev.UsdRecorder(env, out / "rollout.usda")
            ev.rollout(env, policy, steps, recorder=recorder)
            print(f"recording: {recorder.close()}")
        if args.video:
            path = ev.record_video(env, policy, steps, out / "rollout.mp4")
            if path:
                print(f"video: {path}")
    if args.export:
        path = ev.export_policy(runner, args.export, out / ("policy.onnx" if args.export == "onnx" else "policy.pt"))
        print(f"exported: {path}")
    return 0


def _print_table(results: list[dict]) -> None:
    keys = [k for k in results[0] if k not in ("task", "duration_s")]
    fmt = lambda v: "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))  # noqa: E731
    widths = [max(len(k), *(len(fmt(r[k])) for r in results)) for k in keys]
    print("  ".join(k.rjust(w) for k, w in zip(keys, widths)))
    for r in results:
        print("  ".join(fmt(r[k]).rjust(w) for k, w in zip(keys, widths)))


if __name__ == "__main__":
    sys.exit(run_main(main))
