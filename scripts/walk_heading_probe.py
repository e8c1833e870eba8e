"""Can the walking curriculum promote? It moves a world up a level when its episode ended at least half a cell
(4 m) from the cell's centre. This rolls a walking policy out on flat ground under the training's own command draws
(v_x, v_y, and the yaw rate, resampled every 10 s; masses, friction, noise and pushes as in training), every world
for one full episode, once with the yaw-rate command drawn (``env.heading_gain=0``: every walking run so far) and
once steered to a drawn heading (legged_gym's heading command, the walking task's default now), and prints per mode
the distance from the start at the episode's end, the shares of episodes the curriculum would promote and demote
(under half the commanded distance), and the falls.

    python scripts/walk_heading_probe.py --checkpoint checkpoints/walk/heading [--num-envs 64] [--device cpu]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import torch

from kleiyn_newton import evaluation as ev
from kleiyn_newton import training as tr
from kleiyn_newton.cli import ArgumentParser, run_main
from kleiyn_newton.env import KleiynEnv
from kleiyn_newton.kernels.episodes import EPISODE_STATS
from kleiyn_newton.tasks.walk import DEMOTE_COMMAND_SHARE, PROMOTE_CELL_SHARE
from kleiyn_newton.terrain import WalkGridConfig

PROMOTE_M = WalkGridConfig().cell_size * PROMOTE_CELL_SHARE  # the walking grid's cells (env._curriculum)


def first_episodes(env, policy) -> dict[str, np.ndarray]:
    """Each world's first episode, to its end: the distance from the cell centre there, whether it fell, and the
    commanded distance the curriculum's demotion compares it with (the last planar command's speed times the
    episode's length, as ke.update_curriculum computes it)."""
    n, b = env.num_envs, env.buf
    stats = len(env.terms)
    col = {k: stats + EPISODE_STATS.index(k) for k in ("distance", "fell", "length_s")}
    out = {k: np.full(n, np.nan) for k in (*col, "asked")}
    obs = env.get_observations()
    with torch.no_grad():
        for _ in range(int(env.max_episode_length) + 1):
            command = b.command.numpy()[:, :2].copy()  # the step resamples a finished episode's command
            obs, _, done, _ = env.step(policy(obs))
            ended = done.cpu().numpy() > 0
            fresh = ended & np.isnan(out["distance"])
            if fresh.any():
                last = b.last_episode.numpy()
                for k, c in col.items():
                    out[k][fresh] = last[fresh, c]
                out["asked"][fresh] = np.linalg.norm(command[fresh], axis=1) * out["length_s"][fresh]
            if not np.isnan(out["distance"]).any():
                break
    return out


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python scripts/walk_heading_probe.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="walking checkpoint or run directory")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--stochastic", action="store_true", help="sample actions as training does (default: the mean)")
    p.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.5], help="heading_gain per mode (0: drawn)")
    p.add_argument("--json", default=None, help="also write the rows here")
    args = p.parse_args(argv)
    ckpt = tr.find_checkpoint(args.checkpoint)
    train_env, train_cfg = tr.load_task_config(ckpt, "walk")
    rows = []
    for gain in args.gains:
        cfg = copy.deepcopy(train_env)
        cfg.num_envs, cfg.seed, cfg.terrain, cfg.heading_gain = args.num_envs, args.seed, "flat", gain
        cfg.curriculum = dataclasses.replace(cfg.curriculum, mode="fixed", start_level=0)
        env = KleiynEnv(cfg, args.device)
        _, policy = ev.load_policy(ckpt, env, train_cfg, stochastic=args.stochastic)
        ep = first_episodes(env, policy)
        d = ep["distance"]
        promoted = d >= PROMOTE_M
        demoted = ~promoted & (d < DEMOTE_COMMAND_SHARE * ep["asked"])
        rows.append({"heading_gain": gain, "stochastic": args.stochastic, "episodes": int(len(d)),
                     "mean_distance_m": float(np.mean(d)), "median_distance_m": float(np.median(d)),
                     "mean_commanded_distance_m": float(np.mean(ep["asked"])),
                     "promoted_share": float(np.mean(promoted)), "demoted_share": float(np.mean(demoted)),
                     "falls": int(np.sum(ep["fell"] > 0)), "mean_length_s": float(np.mean(ep["length_s"]))})
        r = rows[-1]
        mode = "yaw rate drawn" if gain == 0 else f"heading, gain {gain:g}"
        print(f"{mode}: distance {r['mean_distance_m']:.2f} m (median {r['median_distance_m']:.2f}; commanded "
              f"{r['mean_commanded_distance_m']:.2f}), promoted {r['promoted_share']:.0%}, demoted "
              f"{r['demoted_share']:.0%}, {r['falls']} falls of {r['episodes']}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"checkpoint": str(ckpt), "device": args.device,
                                               "promote_m": PROMOTE_M, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
