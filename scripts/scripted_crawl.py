"""Can the simulated robot climb the chimney at all, at full weight, with a hand-written gait? A feasibility check
for the climbing task that needs no policy.

Every world starts braced on its walls (``env.braced_start_share=1``) and the policy is replaced by an open-loop
crawl through the env's own action pipeline (action scale, joint and torque limits, the motors' speed envelope,
randomised friction, pushes and the external wrench unless ``--calm``): each cycle first *pushes*, all four feet
pressing ``--press`` past their walls while their targets move from ``--drop-high`` to ``--drop-low`` below the hips
(feet held by friction, so the body rises by the difference), then *swings* the legs one at a time (``--order``):
the foot pulls ``--clearance`` off its wall, moves back up to ``--drop-high`` and presses again, while the other
three keep pressing (the stance of ``scripts/braced_hold.py --lift``, held here only ``--swing`` seconds). Prints,
per world, the start and highest waist height before its first episode ends (a fall, or 3 m), when it ended, and
the mean climbing speed.

``--gait interleaved`` pushes a quarter stroke before each swing instead, ``--partner-press`` makes the foot left
alone on a wall press harder while its neighbour swings, and ``--level`` closes a loop on the body's tilt.

    python scripts/scripted_crawl.py [RUN_DIR] [--device cpu] [--worlds 8] [--seconds 10] [--press 0.08]
        [--drop-high 0.18 --drop-low 0.26] [--push 0.4 --swing 0.25 --settle 0.1] [--order FL BR FR BL]
        [--gait phased|interleaved] [--partner-press 0] [--level 0] [--calm] [--trace W] [--set env.X=V ...]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch

from kleiyn_newton import robot
from kleiyn_newton import training as tr
from kleiyn_newton.env import KleiynEnv
from kleiyn_newton.tasks import make_config


def smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def swing_aim(u: float, args) -> tuple[float, float]:
    """A swinging foot at fraction ``u`` of its swing: off the wall and back in a half sine, from the bottom of the
    stroke to its top in the middle half of the swing."""
    press = args.press - (args.press + args.clearance) * math.sin(math.pi * u)
    return press, args.drop_low + (args.drop_high - args.drop_low) * smoothstep((u - 0.25) / 0.5)


def gait_period(args) -> tuple[float, float]:
    """(one leg's segment, the whole cycle) [s]."""
    interleaved = args.gait == "interleaved"
    segment = args.swing + args.settle + (args.push if interleaved else 0.0)
    return segment, len(args.order) * segment + (0.0 if interleaved else args.push)


def foot_targets(t: float, args, legs: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """Per leg at time ``t`` of the gait: (press, drop), the foot's aim past its wall and below its hip [m].

    ``phased``: one push of the whole stroke, then the four swings. ``interleaved``: before each swing a push of a
    quarter stroke, so that the foot leaves its wall while the body still moves up and decelerates, when the walls
    must carry less than its weight (the paper's "recoil")."""
    n, stroke = len(args.order), args.drop_low - args.drop_high
    segment, cycle = gait_period(args)
    s = t % cycle
    if args.gait == "phased":
        if s < args.push:  # all four push the body up
            d = args.drop_high + stroke * smoothstep(s / args.push)
            return {leg: (args.press, d) for leg in legs}
        s -= args.push
    k, s = int(s // segment), s % segment
    swinging = args.order[k]
    aim = {}
    for j, leg in enumerate(args.order):
        if args.gait == "phased":  # legs already swung wait at the top, those still to swing at the bottom
            aim[leg] = (args.press, args.drop_low if j > k else args.drop_high)
        else:  # pushes since the leg's last swing, this segment's in progress (none once it has just swung)
            just_swung = j == k and s >= args.push + args.swing
            pushed = 0.0 if just_swung else (k - j - 1) % n + smoothstep(s / args.push)
            aim[leg] = (args.press, args.drop_high + stroke * pushed / n)
    u = (s - (args.push if args.gait == "interleaved" else 0.0)) / args.swing
    if 0.0 <= u < 1.0:
        # The foot left alone on the swinging foot's wall must press that wall alone: it aims further in.
        partner = next(o for o in legs if o != swinging and robot.LEG_SIGNS[o][0] == robot.LEG_SIGNS[swinging][0])
        aim[partner] = (aim[partner][0] + args.partner_press * math.sin(math.pi * min(1.0, 1.5 * u)), aim[partner][1])
        aim[swinging] = swing_aim(u, args)
    return aim


def crawl_actions(env, gaps: np.ndarray, aim: dict[str, tuple[float, float]], level: float = 0.0) -> np.ndarray:
    """The actions whose PD targets put each foot at its (press, drop) for chimneys ``gaps`` wide (collars and waist
    at zero, as robot.braced_pose), in the action's joint order and units. ``level`` > 0 closes a loop on the tilt:
    each foot's drop grows by ``level`` times the gravity direction's body-frame component towards its corner, so
    that a sinking side or end extends its legs [m per unit of gravity direction]."""
    g = env.buf.gravity_b.numpy()
    names = [j.name for j in robot.SPEC.actuated_joints]
    default = env.c_default.numpy()  # per joint, the action's order
    a = np.zeros((env.num_envs, len(names)), dtype=np.float32)
    for w, gap in enumerate(gaps):
        q = dict(zip(robot.SPEC.joint_names, robot.SPEC.default_joint_pos))
        for leg, (press, drop) in aim.items():
            sx, sy = robot.LEG_SIGNS[leg]
            drop = drop + float(np.clip(level * (sx * g[w, 0] + sy * g[w, 1]), -0.06, 0.06))
            back = -(gap / 2.0 - robot.FOOT_RADIUS - robot.HIP_X + press)
            reach = math.hypot(back, drop) / (0.97 * (robot.THIGH_LENGTH + robot.CALF_LENGTH))
            if reach > 1.0:  # an aim out of reach: the nearest one along the same line from the hip
                back, drop = back / reach, drop / reach
            hip, knee = robot.leg_ik(back, drop)
            q[f"{leg}_hip"], q[f"{leg}_knee"] = sx * hip, sx * knee
        a[w] = [q[n] - default[k] for k, n in enumerate(names)]
    return a / env.cfg.control.action_scale


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", nargs="?", help="a run directory whose config.json to use (default: the climb task's)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=8)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--press", type=float, default=0.08, help="stance feet aim this far past their walls [m]")
    p.add_argument("--clearance", type=float, default=0.03, help="a swinging foot comes this far off its wall [m]")
    p.add_argument("--partner-press", type=float, default=0.0,
                   help="the foot sharing the swinging foot's wall aims this much further in meanwhile [m]")
    p.add_argument("--drop-high", type=float, default=0.18, help="foot below its hip at the top of a stroke [m]")
    p.add_argument("--drop-low", type=float, default=0.26, help="foot below its hip at the bottom of a stroke [m]")
    p.add_argument("--push", type=float, default=0.4, help="the four-foot push [s]")
    p.add_argument("--swing", type=float, default=0.25, help="one foot's swing [s]")
    p.add_argument("--settle", type=float, default=0.1, help="all four pressing after each swing [s]")
    p.add_argument("--gait", choices=("phased", "interleaved"), default="phased")
    p.add_argument("--order", nargs="+", choices=robot.LEGS, default=["FL", "BR", "FR", "BL"])
    p.add_argument("--level", type=float, default=0.0, help="tilt feedback on the feet's drops [m], 0: open loop")
    p.add_argument("--calm", action="store_true", help="no pushes and no external wrench")
    p.add_argument("--trace", type=int, metavar="W", help="print world W's waist height and tilt every 0.1 s")
    p.add_argument("--set", nargs="*", default=[], metavar="env.X=V", help="more config overrides")
    args = p.parse_args()
    if args.run:
        env_cfg, train_cfg = tr.load_config(Path(args.run))
    else:
        env_cfg, train_cfg = make_config("climb"), tr.default_train_cfg("climb")
    sets = ["env.braced_start_share=1.0", f"env.num_envs={args.worlds}", "env.weight_assist.enabled=False"]
    if args.calm:
        sets += ["env.randomization.push_velocity=(0.0,0.0)", "env.randomization.external_force=0.0",
                 "env.randomization.external_torque=0.0"]
    tr.apply_overrides(env_cfg, train_cfg, sets + list(args.set))
    env = KleiynEnv(env_cfg, args.device)
    env._restart_all()
    widths = env.table.params["width"][env.buf.cell.numpy()]
    steps = round(args.seconds / env.step_dt)
    cycle = gait_period(args)[1]
    print(f"chimney widths {np.round(widths, 2)} m; gait cycle {cycle:.2f} s, stroke "
          f"{args.drop_low - args.drop_high:.3f} m; gravity {env_cfg.gravity} m/s^2")
    start = env.buf.base_pos.numpy()[:, 2].copy()
    names = [j.name for j in robot.SPEC.actuated_joints]
    best, first_fall, largest = start.copy(), np.full(env.num_envs, np.nan), 0.0
    for s in range(steps):
        a = crawl_actions(env, widths, foot_targets(s * env.step_dt, args, robot.LEGS), args.level)
        largest = max(largest, float(np.abs(a).max()))
        env.step(torch.as_tensor(a, device=env.device))
        z = env.buf.base_pos.numpy()[:, 2]
        up = np.isnan(first_fall)
        if args.trace is not None and up[args.trace] and (s + 1) % 5 == 0:
            g = env.buf.gravity_b.numpy()[args.trace]
            tau = env.buf.torque.numpy()[args.trace]
            legs = " ".join(f"{leg} {max(abs(tau[k]) for k, j in enumerate(names) if j.startswith(leg)):4.1f}"
                            for leg in robot.LEGS)
            print(f"t {(s + 1) * env.step_dt:5.2f} s: z {z[args.trace]:.3f} m, gravity in the body frame "
                  f"({g[0]:+.2f}, {g[1]:+.2f}, {g[2]:+.2f}); largest |torque| per leg [N m] {legs}, waist "
                  f"{abs(tau[names.index(robot.WAIST_JOINT)]):4.1f}")
        ended = env.buf.reset.numpy().astype(bool)  # fell, succeeded or timed out: z is the next episode's start now
        best[up & ~ended] = np.maximum(best[up & ~ended], z[up & ~ended])
        first_fall[up & ended] = (s + 1) * env.step_dt
    alive = np.where(np.isnan(first_fall), args.seconds, first_fall)
    print(f"largest |action| {largest:.2f}")
    for w in range(env.num_envs):
        print(f"world {w}: width {widths[w]:.2f} m, start {start[w]:.2f} m, highest {best[w]:.2f} m "
              f"(+{best[w] - start[w]:.2f}), "
              f"{'no fall' if np.isnan(first_fall[w]) else f'ended at {first_fall[w]:.2f} s'}, "
              f"{(best[w] - start[w]) / alive[w]:.3f} m/s")
    print(f"mean gain {np.mean(best - start):.2f} m, {int(np.isnan(first_fall).sum())} of {env.num_envs} still up")


if __name__ == "__main__":
    main()
