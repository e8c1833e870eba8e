"""Shared fixtures. Every simulation runs on the Warp CPU device; worlds are tiny and built once per session,
because Warp compiles each kernel on first use."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

sys.path.insert(0, str(Path(__file__).parent))  # the numpy references beside the tests

wp.config.log_level = wp.LOG_WARNING  # no banner, no per-module load lines
DEVICE = "cpu"


@pytest.fixture(scope="session")
def device() -> str:
    return DEVICE


@pytest.fixture(scope="session")
def standing_run():
    """Two worlds PD-held at the default pose on flat ground for 2 s, recorded every control step."""
    from kleiyn_newton.world import World

    world = World(2, DEVICE)
    world.capture()
    idx = world.index
    rec = {"joint_q": [], "joint_qd": [], "body_q": [], "torque": []}
    steps = round(2.0 / world.sim.control_dt)
    for _ in range(steps):
        world.step()
        rec["joint_q"].append(world.joint_q())
        rec["joint_qd"].append(world.joint_qd())
        rec["body_q"].append(world.body_q())
        rec["torque"].append(world.joint_torque.numpy().reshape(world.num_worlds, idx.dofs_per_world).copy())
    out = {k: np.stack(v) for k, v in rec.items()}  # (steps, worlds, ...)
    out["world"] = world
    return out
