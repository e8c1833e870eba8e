"""The robot USD: generated from the spec, committed unchanged, and imported by Newton as specified."""

from __future__ import annotations

import numpy as np
import pytest

import newton
from kleiyn_newton import robot
from kleiyn_newton.assets.__main__ import main as assets_main
from kleiyn_newton.assets.robot import robot_usd_text
from kleiyn_newton.paths import ROBOT_USD, USD_DIR
from kleiyn_newton.world import robot_builder

# The documented DOF order (README "Robot"): front legs, waist, hind legs; collar, hip, knee within a leg.
DOCUMENTED_JOINT_ORDER = [
    "FL_collar", "FL_hip", "FL_knee",
    "FR_collar", "FR_hip", "FR_knee",
    "waist",
    "BL_collar", "BL_hip", "BL_knee",
    "BR_collar", "BR_hip", "BR_knee",
]  # fmt: skip


def test_committed_usd_equals_generator_output():
    assert ROBOT_USD.read_text() == robot_usd_text(), "assets/usd is stale: run `python -m kleiyn_newton.assets`"
    assert assets_main(["--check", "--out", str(USD_DIR)]) == 0


def test_assets_check_flags_a_stale_file(tmp_path, capsys):
    (tmp_path / ROBOT_USD.name).write_text(robot_usd_text().replace("4.5514", "4.6"))
    assert assets_main(["--check", "--out", str(tmp_path)]) == 1
    assert "stale" in capsys.readouterr().err


@pytest.fixture(scope="module", params=[True, False], ids=["waist", "no_waist"])
def model(request):
    b = robot_builder(waist=request.param)
    b.add_ground_plane()
    return request.param, b.finalize(device="cpu")


def _revolute_names(model):
    jt = model.joint_type.numpy()
    return [lbl.rsplit("/", 1)[-1] for lbl, t in zip(model.joint_label, jt) if t == int(newton.JointType.REVOLUTE)]


def test_joints_links_and_mass(model):
    waist, m = model
    names = _revolute_names(m)
    expected = DOCUMENTED_JOINT_ORDER if waist else [j for j in DOCUMENTED_JOINT_ORDER if j != "waist"]
    assert names == expected
    assert list(robot.JOINT_NAMES) == DOCUMENTED_JOINT_ORDER
    # Floating base (7 coordinates, 6 DOFs) plus one per revolute joint.
    assert m.joint_coord_count == 7 + len(expected) and m.joint_dof_count == 6 + len(expected)
    assert m.body_count == 18
    assert abs(float(m.body_mass.numpy().sum()) - 18.0) <= 0.18
    jt = dict(zip([lbl.rsplit("/", 1)[-1] for lbl in m.joint_label], m.joint_type.numpy()))
    assert jt["waist"] == int(newton.JointType.REVOLUTE if waist else newton.JointType.FIXED)


def test_joint_properties_follow_the_motors(model):
    waist, m = model
    names = _revolute_names(m)
    dof = {n: 6 + i for i, n in enumerate(names)}
    effort, vel = m.joint_effort_limit.numpy(), m.joint_velocity_limit.numpy()
    lo, hi = m.joint_limit_lower.numpy(), m.joint_limit_upper.numpy()
    ke = m.joint_target_ke.numpy()
    for n in names:
        j = robot.SPEC.joint(n)
        peak, speed = (48.0, 23.0) if n == "waist" else (24.8, 15.5)  # AK10-9 / AK70-10 datasheets
        assert effort[dof[n]] == pytest.approx(peak, rel=1e-5)
        assert vel[dof[n]] == pytest.approx(speed, rel=1e-4)
        assert (lo[dof[n]], hi[dof[n]]) == pytest.approx((j.lower, j.upper), abs=1e-5)
        assert lo[dof[n]] <= j.default <= hi[dof[n]]
        assert ke[dof[n]] == pytest.approx(j.kp, rel=1e-5)


def test_body_length_from_the_collision_boxes(model):
    _, m = model
    state = m.state()
    newton.eval_fk(m, m.joint_q, m.joint_qd, state)
    body_q = state.body_q.numpy()
    xs = []
    for s in np.flatnonzero(m.shape_type.numpy() == int(newton.GeoType.BOX)):
        b = m.shape_body.numpy()[s]
        half = m.shape_scale.numpy()[s]
        centre = body_q[b, :3] + m.shape_transform.numpy()[s, :3]  # body frames are level in the default pose
        xs += [centre[0] - half[0], centre[0] + half[0]]
    assert len(xs) == 4  # the two body links
    assert max(xs) - min(xs) == pytest.approx(0.76, abs=0.01)


def test_feet_have_friction_priority_over_terrain(model):
    _, m = model
    prio = m.mujoco.geom_priority.numpy()
    mu = m.shape_material_mu.numpy()
    feet = [m.shape_body.numpy()[s] for s in np.flatnonzero(prio > 0)]
    labels = sorted(m.body_label[b].rsplit("/", 1)[-1] for b in feet)
    assert labels == sorted(robot.FOOT_LINKS)
    assert np.allclose(mu[prio > 0], 0.8)
