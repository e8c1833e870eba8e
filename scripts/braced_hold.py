"""Can the climbing env's action pipeline hold the robot braced on the walls? A feasibility check for braced starts.

Every world starts braced (``env.braced_start_share=1``) and the policy is replaced by constant actions whose PD
targets put each foot ``beyond`` metres past its wall (tests/test_world.py's bracing test aims 0.10 m), through the
env's own action scale, joint limits, motor torque limits and randomised friction. Prints the waist height over 2 s
and the largest action needed: how far a policy's outputs must move from zero to stay up.

    python scripts/braced_hold.py [RUN_DIR] [--device cpu] [--worlds 4]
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


def pressing_actions(env, beyond: float) -> np.ndarray:
    """Per world, the actions whose targets put every foot ``beyond`` past its wall: the braced stance of a chimney
    ``2 * beyond`` wider (World.braced_joint_q), in the action's joint order and units."""
    cells = env.buf.cell.numpy()
    q = env.world.braced_joint_q(env.table.origins[cells], env.table.params["width"][cells] + 2.0 * beyond)
    coords = [RobotIndex.ROOT_COORDS + env.index.joint(j.name) for j in robot.SPEC.actuated_joints]
    return ((q[:, coords] - env.c_default.numpy()) / env.cfg.control.action_scale).astype(np.float32)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", nargs="?", help="a run directory whose config.json to use (default: the climb task's)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=4)
    p.add_argument("--beyond", type=float, nargs="+", default=[0.0, 0.05, 0.10, 0.15])
    args = p.parse_args()
    if args.run:
        env_cfg, train_cfg = tr.load_config(Path(args.run))
    else:
        env_cfg, train_cfg = make_config("climb"), tr.default_train_cfg("climb")
    tr.apply_overrides(env_cfg, train_cfg, ["env.braced_start_share=1.0", f"env.num_envs={args.worlds}"])
    env = KleiynEnv(env_cfg, args.device)
    steps = round(2.0 / env.step_dt)
    print(f"chimney widths {np.round(env.table.params['width'][env.buf.cell.numpy()], 2)} m, foot friction "
          f"{env_cfg.randomization.foot_friction}, action scale {env_cfg.control.action_scale} rad")
    for beyond in args.beyond:
        env._restart_all()
        a = pressing_actions(env, beyond)
        z = np.zeros((steps, env.num_envs))
        for s in range(steps):
            env.step(torch.as_tensor(a, device=env.device))
            z[s] = env.buf.base_pos.numpy()[:, 2]
        at = [round(t / env.step_dt) - 1 for t in (0.5, 1.0, 2.0)]
        print(f"feet {beyond:.2f} m past the walls: largest |action| {np.abs(a).max():.2f}; mean waist height "
              f"{z[0].mean():.2f} m after the first step, {' '.join(f'{z[k].mean():.2f}' for k in at)} m at 0.5, 1, 2 s; "
              f"lowest of any world {z.min():.2f} m")


if __name__ == "__main__":
    main()
