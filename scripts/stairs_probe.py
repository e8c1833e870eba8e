"""Why does the walking policy stall up 150 mm stairs at 0.5 m/s but not at 1 m/s? This rolls a walking policy out up
the evaluation's stairs (analysis.walk's cell: 150 mm risers, 0.35 m treads, a 1.6 m plateau to start on) and on flat
ground, for each commanded speed, and measures the feet:
- swings (a foot off the treads, from liftoff to its next tread contact): how many per foot and second, how long, how
  high each lifts its foot over where it left the tread, the share that lifts it by more than a riser, and the share
  "stubbed" (touching a riser's face on the way);
- contacts on a riser's face: a foot contact whose force is mostly horizontal (|f_xy| > 0.8 |f|; on a tread friction
  keeps |f_xy| under mu <= 0.95 of the normal force, 0.69 of |f|), and the walking reward's stumble term (legged_gym's
  stricter |f_xy| > 5 |f_z|, any foot): the share of steps it is 1;
- the share of steps the collision term counts a link (the body halves, the scapulae) touching anything (the robot
  high-centred on a nosing);
- the share of steps the body stands still (v_x < 0.1 m/s) while commanded on, of those the share with a front foot
  against a riser in that step or the five before, and where it stands in the others: how many treads its front feet
  stand above its hind ones.

    python scripts/stairs_probe.py --checkpoint checkpoints/walk/heading [--vx 0.5 1.0] [--num-envs 32]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton import evaluation as ev
from kleiyn_newton import robot
from kleiyn_newton import terrain as T
from kleiyn_newton import training as tr
from kleiyn_newton.analysis import format_or_dash as fmt
from kleiyn_newton.cli import ArgumentParser, UserError, run_main
from kleiyn_newton.env import CACHE_DIR
from kleiyn_newton.kernels.rewards import CONTACT_BODIES, PENALIZED
from kleiyn_newton.terrain import WalkGridConfig

CONTACT_N = 1.0  # [N] a foot is on something when its contact force is above this (as in feet_air_time)
RISER_SHARE = 0.8  # |F_xy| / |F| above this: the contact is on a vertical face
STILL_MPS = 0.1


class FootRecorder:
    """analysis.walk's rollout recorder (``recorder(env, t)``): per step the feet's positions and contact forces
    (steps x worlds x feet x 3), and the reward kernel's own stumble and collision terms (steps x worlds); each
    world's cell centre, its spawn point."""

    def __init__(self):
        self.pos, self.force, self.stumble, self.collision = [], [], [], []
        self.origin = None

    def __call__(self, env, t: int):
        if self.origin is None:  # the first step: the index arrays, the same for every step after
            idx, n = env.index, env.num_envs
            feet = np.asarray(idx.foot_bodies)
            self.origin = env.c_cell_origin.numpy()[env.buf.cell.numpy()]
            self._bodies = np.arange(n)[:, None] * idx.bodies_per_world + feet
            self._rows = np.arange(n)[:, None] * CONTACT_BODIES + PENALIZED + np.arange(len(feet))[None, :]  # sensor's
        self.pos.append(env.world.state_0.body_q.numpy()[self._bodies][..., :3])
        self.force.append(env.sensor.total_force.numpy()[self._rows])
        self.stumble.append(env.term_view("stumble").cpu().numpy() > 0)
        self.collision.append(env.term_view("collision").cpu().numpy() > 0)

    def traces(self, trace: dict) -> dict[str, np.ndarray]:
        """foot_stats' input: these records beside the rollout's forward speed and first-episode mask."""
        return {"pos": np.stack(self.pos), "force": np.stack(self.force), "stumble": np.stack(self.stumble),
                "body_touch": np.stack(self.collision), "vx": trace["vx"], "alive": trace["alive"],
                "dt": trace["dt"], "origin": self.origin}


def foot_stats(tr_: dict, feet: tuple[str, ...], riser_m: float, tread_of=None) -> dict:
    """Per front and hind feet: the swings (a foot's steps off the treads, from liftoff to its next tread contact, both
    inside the first episode; a touch on a riser's face on the way is part of the swing, and "stubbed") and the
    contacts on a riser's face; and the steps the body stands still, the stumble term's steps. Shares are of the first
    episode's steps (per foot for the contacts). ``tread_of(x, y)``: the index of the tread under a point relative to
    the cell centre (0: the plateau), for where the robot stands still without a riser touch."""
    pos, force, alive, dt = tr_["pos"], tr_["force"], tr_["alive"], tr_["dt"]
    mag = np.linalg.norm(force, axis=-1)
    horizontal = np.linalg.norm(force[..., :2], axis=-1)
    contact = mag > CONTACT_N
    riser = contact & (horizontal > RISER_SHARE * mag)
    tread = contact & ~riser
    steps = max(1, alive.sum())
    out = {}
    groups = {"front": [k for k, f in enumerate(feet) if f.startswith("F")],
              "hind": [k for k, f in enumerate(feet) if f.startswith("B")]}
    for group, ks in groups.items():
        lift, length, stubbed = [], [], []
        for w in range(pos.shape[1]):
            for k in ks:
                on = tread[:, w, k] & alive[:, w]
                for off in np.flatnonzero(on[:-1] & ~on[1:]) + 1:  # the first step off the tread
                    back = np.flatnonzero(on[off:])
                    if not back.size:  # still off it when the episode ended
                        continue
                    land = off + back[0]
                    lift.append(pos[off:land, w, k, 2].max() - pos[off - 1, w, k, 2])
                    length.append((land - off) * dt)
                    stubbed.append(riser[off:land, w, k].any())
        out[group] = {
            "swings": len(lift),
            "swings_per_s": len(lift) / (steps * dt * len(ks)),  # per foot
            "lift_m": float(np.mean(lift)) if lift else None,
            "lift_p10_m": float(np.percentile(lift, 10)) if lift else None,
            "over_riser_share": float(np.mean(np.asarray(lift) > riser_m)) if lift else None,
            "stubbed_share": float(np.mean(stubbed)) if stubbed else None,
            "swing_s": float(np.mean(length)) if length else None,
            "riser_contact_share": float((riser[:, :, ks] & alive[..., None]).sum() / (steps * len(ks))),
        }
    still = (tr_["vx"] < STILL_MPS) & alive
    out["still_share"] = float(still.sum() / steps)
    # of those steps, the share with a front foot against a riser's face (during that step or the 5 before it)
    pressed = riser[:, :, groups["front"]].any(axis=-1)
    recent = pressed.copy()
    for lag in range(1, 6):
        recent[lag:] |= pressed[:-lag]
    out["still_at_riser_share"] = float((still & recent).sum() / max(1, still.sum()))
    # standing still without a touch: how many treads the front feet stand above the hind ones
    out["still_untouched_tread_gap"] = None
    if tread_of is not None and (still & ~recent).any():
        rel = pos - tr_["origin"][None, :, None, :]
        index = tread_of(rel[..., 0], rel[..., 1])
        gap = index[..., groups["front"]].mean(axis=-1) - index[..., groups["hind"]].mean(axis=-1)
        out["still_untouched_tread_gap"] = float(gap[still & ~recent].mean())
    out["stumble_share"] = float((tr_["stumble"] & alive).sum() / steps)  # the walking reward's stumble term
    out["body_touch_share"] = float((tr_["body_touch"] & alive).sum() / steps)
    out["mean_vx_mps"] = float(tr_["vx"][alive].mean()) if alive.any() else None
    return out


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True, help="a walking run directory or checkpoint")
    p.add_argument("--vx", type=float, nargs="+", default=[0.5, 1.0])
    p.add_argument("--step-height", type=float, default=0.15)
    p.add_argument("--num-envs", type=int, default=32, help="episodes per speed and ground")
    p.add_argument("--duration", type=float, default=8.0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", type=Path, help="also write the numbers here")
    args = p.parse_args(argv)
    if args.num_envs < 1 or args.duration <= 0 or args.step_height <= 0:
        p.error("--num-envs, --duration and --step-height must be positive")
    ckpt = tr.find_checkpoint(args.checkpoint)
    train_env, train_cfg = tr.load_config(ckpt.parent)
    if train_env.task != "walk":
        raise UserError(f"{ckpt} is a {train_env.task} policy: the stairs probe needs a walking one")
    results = []
    for ground in ("flat", "stairs_up"):
        recorder = FootRecorder()
        _, _, trace, _ = ev.walk_condition(ckpt, train_env, train_cfg, args.vx, num_envs=args.num_envs,
                                           duration=args.duration, device=args.device, seed=0, ground=ground,
                                           step_height=args.step_height, cache=CACHE_DIR, recorder=recorder)
        tread_of = None
        if ground != "flat":
            grid = WalkGridConfig()  # the evaluation cell's treads and plateau (terrain.walk_eval_grid)
            height = T.stairs_height(ev.stairs_cell_size(ev.walk_reach(args.vx, args.duration)), args.step_height,
                                     grid.step_width, grid.plateau, up=True)
            tread_of = lambda x, y: np.rint(height(x, y) / args.step_height)  # noqa: E731
        traces = recorder.traces(trace)
        for k, v in enumerate(args.vx):
            w = ev.speed_worlds(k, args.num_envs)
            part = {key: traces[key][:, w] for key in ("pos", "force", "stumble", "body_touch", "vx", "alive")}
            part.update(origin=traces["origin"][w], dt=traces["dt"])
            stats = foot_stats(part, robot.LEGS, args.step_height, tread_of)
            results.append({"ground": ground, "vx_ref_mps": v, **stats})
    print("| ground | v_x_ref [m/s] | mean v_x [m/s] | still (at a riser) | still without a touch: front - hind treads "
          "| front swings [1/s] | front lift [m] (p10) | front / hind swings over a riser | front swings stubbed | "
          "front swing [s] | hind lift [m] | front / hind on a riser | stumble | body touching |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        f, h = r["front"], r["hind"]
        print(f"| {r['ground']} | {r['vx_ref_mps']:.2f} | {fmt(r['mean_vx_mps'])} | {r['still_share']:.2f} "
              f"({r['still_at_riser_share']:.2f}) | {fmt(r['still_untouched_tread_gap'], '.2f')} | "
              f"{f['swings_per_s']:.2f} | {fmt(f['lift_m'])} ({fmt(f['lift_p10_m'])}) | "
              f"{fmt(f['over_riser_share'])} / {fmt(h['over_riser_share'])} | {fmt(f['stubbed_share'])} | "
              f"{fmt(f['swing_s'])} | {fmt(h['lift_m'])} | {f['riser_contact_share']:.3f} / "
              f"{h['riser_contact_share']:.3f} | {r['stumble_share']:.3f} | {r['body_touch_share']:.3f} |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
