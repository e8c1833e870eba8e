"""The policies shipped under checkpoints/ still do what they were shipped for (issue 8, part 4: the walking policy
walks forward at least 1 m in 4 s on flat ground), so that a change to the environment, the robot or the loader
cannot silently break them. The distance is the base's world-frame displacement, read from the simulation state,
not from anything the policy or the reward reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kleiyn_newton import evaluation as ev
from kleiyn_newton import training as tr

ROOT = Path(__file__).resolve().parents[1]
WALK_RUN = ROOT / "checkpoints" / "walk" / "lowstd_ramp"


def forward_displacement(run: Path, v_x: float, seconds: float, device: str) -> tuple[float, float, bool]:
    """One world on flat ground commanded (v_x, 0, 0) from the standing start: the base's x and y displacement in
    the world frame after ``seconds``, and whether the episode ended (a fall or a reset) before that."""
    ckpt = tr.find_checkpoint(run)
    train_env, train_cfg = tr.load_config(ckpt.parent)
    # The episode outlasts the rollout, so that the last step's state is still this episode's (a time-out resets).
    cfg = ev.eval_config(train_env, num_envs=1, duration=seconds + 1.0, terrain="flat",
                         commands={"v_x": (v_x, v_x), "v_y": (0.0, 0.0), "omega_z": (0.0, 0.0)})
    env, _, policy = ev.commanded_policy(cfg, "flat ground", ckpt, train_cfg,
                                         np.array([[v_x, 0.0, 0.0]], dtype=np.float32), device=device, seed=0)
    start = env.buf.base_pos.numpy()[0].copy()
    trace = ev.rollout(env, policy, round(seconds / cfg.sim.control_dt))
    end = env.buf.base_pos.numpy()[0]
    return float(end[0] - start[0]), float(end[1] - start[1]), bool(trace["ended"][0] >= 0)


def test_shipped_walking_policy_walks_forward_1m_in_4s(device):
    dx, dy, ended = forward_displacement(WALK_RUN, v_x=1.0, seconds=4.0, device=device)
    assert not ended, "the episode ended (fell) within 4 s"
    assert dx >= 1.0, f"walked {dx:.2f} m forward in 4 s"
    assert abs(dy) < dx, f"went more sideways ({dy:.2f} m) than forward ({dx:.2f} m)"
