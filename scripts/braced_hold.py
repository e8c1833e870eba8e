"""Can the climbing env's action pipeline hold the robot braced on the walls? A feasibility check for braced starts.

Every world starts braced (``env.braced_start_share=1``) and the policy is replaced by constant actions whose PD
targets put each foot ``beyond`` metres past its wall (tests/test_world.py's bracing test aims 0.10 m), through the
env's own action scale, joint limits, motor torque limits and randomised friction. Prints the waist height over 2 s
and the largest action needed: how far a policy's outputs must move from zero to stay up.

``--gap G ...`` aims every world at the braced stance of one chimney G wide instead, whatever its own walls (what a
default pose for climbing, blind to the wall, would hold at zero action), and ``--from-floor`` starts the worlds
standing on the floor as training does. Both print the tilt (the body's gravity z, -1 level) and the falls as well.

``--lift LEG`` (FL, FR, BL or BR) pulls that foot ``--lift-clearance`` short of its wall after ``--lift-at`` seconds
of pressing, leaving the other three pressing: the stance a climbing gait passes through with one foot in the air,
where the foot alone on its wall must hold that wall's whole share (analysis.torque --feet 3).

    python scripts/braced_hold.py [RUN_DIR] [--device cpu] [--worlds 4] [--gap 1.0 1.2] [--from-floor] [--seconds 2]
                                  [--lift FL --lift-at 0.5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from kleiyn_newton import robot
from kleiyn_newton import training as tr
from kleiyn_newton.env import KleiynEnv
from kleiyn_newton.tasks import make_config
from kleiyn_newton.world import RobotIndex


def pressing_actions(env, gaps: np.ndarray) -> np.ndarray:
    """Per world, the actions whose targets are the braced stance of a chimney ``gaps`` wide
    (World.braced_joint_q), in the action's joint order and units."""
    cells = env.buf.cell.numpy()
    q = env.world.braced_joint_q(env.table.origins[cells], gaps)
    coords = [RobotIndex.ROOT_COORDS + env.index.joint(j.name) for j in robot.SPEC.actuated_joints]
    return ((q[:, coords] - env.c_default.numpy()) / env.cfg.control.action_scale).astype(np.float32)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", nargs="?", help="a run directory whose config.json to use (default: the climb task's)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=4)
    p.add_argument("--beyond", type=float, nargs="+", default=[0.0, 0.05, 0.10, 0.15],
                   help="feet this far past each world's own walls [m]")
    p.add_argument("--gap", type=float, nargs="+", help="instead of --beyond: the stance of one chimney this wide [m]")
    p.add_argument("--from-floor", action="store_true", help="standing starts on the floor instead of braced ones")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--lift", choices=robot.LEGS, help="lift this foot off its wall after --lift-at seconds")
    p.add_argument("--lift-at", type=float, default=0.5)
    p.add_argument("--lift-clearance", type=float, default=0.05, help="lifted foot this far short of its wall [m]")
    args = p.parse_args()
    if args.run:
        env_cfg, train_cfg = tr.load_config(Path(args.run))
    else:
        env_cfg, train_cfg = make_config("climb"), tr.default_train_cfg("climb")
    share = 0.0 if args.from_floor else 1.0
    tr.apply_overrides(env_cfg, train_cfg, [f"env.braced_start_share={share}", f"env.num_envs={args.worlds}"])
    env = KleiynEnv(env_cfg, args.device)
    steps = round(args.seconds / env.step_dt)
    widths = env.table.params["width"][env.buf.cell.numpy()]
    print(f"chimney widths {np.round(widths, 2)} m, foot friction {env_cfg.randomization.foot_friction}, action scale "
          f"{env_cfg.control.action_scale} rad, {'standing' if args.from_floor else 'braced'} starts")
    aims = [(f"a {g:.2f} m chimney's stance", np.full(env.num_envs, g)) for g in args.gap or []] or \
        [(f"feet {b:.2f} m past the walls", widths + 2.0 * b) for b in args.beyond]
    at = [round(t / env.step_dt) - 1 for t in (0.5, 1.0, 1.5, 2.0, 4.0, 8.0) if t <= args.seconds]
    lift_step = round(args.lift_at / env.step_dt)
    for name, gaps in aims:
        env._restart_all()
        a = pressing_actions(env, gaps)
        if args.lift:  # the lifted leg aims at the stance of walls 2 x clearance narrower, the others as before
            lifted = [k for k, j in enumerate(robot.SPEC.actuated_joints) if j.name.startswith(args.lift + "_")]
            a_lift = a.copy()
            a_lift[:, lifted] = pressing_actions(env, widths - 2.0 * args.lift_clearance)[:, lifted]
            name += f", {args.lift} lifted at {args.lift_at:g} s"
        z, falls, first_fall = np.zeros((steps, env.num_envs)), 0, np.full(env.num_envs, np.nan)
        for s in range(steps):
            held = a_lift if args.lift and s >= lift_step else a
            env.step(torch.as_tensor(held, device=env.device))
            z[s] = env.buf.base_pos.numpy()[:, 2]
            fell = env.buf.fell.numpy().astype(bool)
            falls += int(fell.sum())
            first_fall[fell & np.isnan(first_fall)] = (s + 1) * env.step_dt
        gz = env.buf.gravity_b.numpy()[:, 2]
        print(f"{name}: largest |action| {np.abs(a).max():.2f}; mean waist height {z[0].mean():.2f} m after the "
              f"first step, {' '.join(f'{z[k].mean():.2f}' for k in at)} m at "
              f"{', '.join(f'{(k + 1) * env.step_dt:g}' for k in at)} s; lowest of any world {z.min():.2f} m; "
              f"gravity z at the end {gz.mean():.2f} (-1: level); falls {falls}, each world's first at "
              f"{' '.join('-' if np.isnan(t) else f'{t:.2f}' for t in first_fall)} s")


if __name__ == "__main__":
    main()
