"""The policies shipped under checkpoints/ still do what they were shipped for (issue 8, part 4: the walking policy
walks forward at least 1 m in 4 s on flat ground; issue 7: the climbing policy climbs at least 0.5 m within 4 s from
the standing start between 0.90 m walls), so that a change to the environment, the robot or the loader cannot
silently break them. Distances and heights are the base's, in the world frame, read from the simulation state, not
from anything the policy or the reward reports."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from kleiyn_newton import evaluation as ev
from kleiyn_newton import training as tr

ROOT = Path(__file__).resolve().parents[1]
WALK_RUN = ROOT / "checkpoints" / "walk" / "heading_stumble"
CLIMB_RUN = ROOT / "checkpoints" / "climb" / "grip_seeds32"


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


def climb_rollout(run: Path, width: float, seconds: float, device: str, tmp: Path) -> dict:
    """One world between walls ``width`` apart (the level the policy trained on: 0.3 m corner arcs, no roughness),
    commanded v_z = 0.5 m/s from the floor at full weight, feet' friction drawn from the target's range (0.7-0.95):
    the base's highest point within ``seconds`` over its start ("gain"), whether it fell within them ("fell"), and
    the environment and policy at the end ("env", "policy")."""
    ckpt = tr.find_checkpoint(run)
    train_env, train_cfg = tr.load_config(ckpt.parent)
    train_env = dataclasses.replace(
        train_env, randomization=dataclasses.replace(train_env.randomization, foot_friction=(0.7, 0.95)))
    # The episode outlasts the window, so that a time-out cannot end it within.
    env, runner, trace = ev.climb_condition(ckpt, train_env, train_cfg, width, [0.5], num_envs=1,
                                            duration=seconds + 1.0, device=device, seed=0, radius=0.3,
                                            roughness=0.0, cache=tmp)
    steps = round(seconds / env.step_dt)
    z = trace["z"][:steps, 0][trace["alive"][:steps, 0]]
    return {"gain": float(z.max() - trace["z0"][0]), "fell": bool(trace["fell"][0]) and trace["ended"][0] < steps,
            "env": env, "policy": runner.get_inference_policy(env.device)}


@pytest.fixture(scope="module")
def shipped_climb(device, tmp_path_factory):
    return climb_rollout(CLIMB_RUN, width=0.9, seconds=4.0, device=device, tmp=tmp_path_factory.mktemp("climb"))


def test_shipped_climbing_policy_climbs_half_a_metre_in_4s(shipped_climb):
    assert not shipped_climb["fell"], "fell within 4 s"
    assert shipped_climb["gain"] >= 0.5, f"climbed {shipped_climb['gain']:.2f} m in 4 s"


def test_shipped_climbing_onnx_is_the_checkpoints_actor(shipped_climb):
    """The ONNX actor shipped beside the checkpoint (model_<iteration>.onnx, play.py --export onnx) gives the
    checkpoint's deterministic actions, observation normaliser included, on the climb's last observations."""
    ort = pytest.importorskip("onnxruntime")
    ckpt = tr.find_checkpoint(CLIMB_RUN)
    onnx_path = ckpt.with_suffix(".onnx")
    assert onnx_path.is_file(), f"no exported actor beside {ckpt.name}"
    obs = shipped_climb["env"].get_observations()
    with torch.inference_mode():
        expected = shipped_climb["policy"](obs).cpu().numpy()
    session = ort.InferenceSession(str(onnx_path))
    got = session.run(["actions"], {"obs": obs["policy"].cpu().numpy().astype(np.float32)})[0]
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=1e-5)
