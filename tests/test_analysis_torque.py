"""The static torque assessment: its Jacobian against finite differences of the forward kinematics, its torques
against moments computed by hand, its force model against the paper's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from kleiyn_newton import robot as R
from kleiyn_newton.analysis import torque as T


def _random_reachable(rng, n):
    out = []
    while len(out) < n:
        q = T.leg_angles(rng.uniform(-0.1, 0.45), rng.uniform(-0.45, 0.2))
        if q is not None:
            q[f"{T.LEG}_collar"] = rng.uniform(*R.COLLAR_RANGE)  # the Jacobian must hold off the plane too
            out.append(q)
    return out


def test_jacobian_matches_finite_differences_of_the_forward_kinematics():
    rng = np.random.default_rng(0)
    eps = 1e-6
    for q in _random_reachable(rng, 20):
        numeric = np.zeros((3, 3))
        for k, name in enumerate(T.LEG_JOINTS):
            hi, lo = dict(q), dict(q)
            hi[name] += eps
            lo[name] -= eps
            numeric[:, k] = (T.foot_position(hi) - T.foot_position(lo)) / (2 * eps)
        np.testing.assert_allclose(T.foot_jacobian(q), numeric, atol=1e-7)


def test_leg_angles_put_the_foot_where_asked_or_refuse():
    hip = T.hip_position()
    for forward, height in [(0.2, -0.3), (0.0, -0.4), (0.35, -0.1), (0.1, 0.1)]:
        q = T.leg_angles(forward, height)
        assert q is not None
        foot = T.foot_position(q)
        np.testing.assert_allclose([foot[0] - hip[0], foot[2] - hip[2]], [forward, height], atol=1e-9)
        assert q[f"{T.LEG}_knee"] < 0  # front knee bent its documented way
    assert T.leg_angles(0.5, -0.3) is None  # beyond thigh + calf (0.485 m)
    assert T.leg_angles(0.0, -0.485) is None  # straight leg: past the knee's limit


def test_bracing_force_is_the_weight_share_held_by_friction_at_its_limit():
    f = T.bracing_force(20.0, 0.8)
    # 20 kg * 9.81 / 4 = 49.05 N up (friction); 49.05 / 0.8 = 61.3125 N normal, towards the robot.
    np.testing.assert_allclose(f, [-61.3125, 0.0, 49.05])
    # One foot lifted: the wall with one foot holds half the weight, 98.1 N up, 122.625 N normal.
    np.testing.assert_allclose(T.bracing_force(20.0, 0.8, feet=3), [-122.625, 0.0, 98.1])
    with pytest.raises(ValueError, match="3 or 4 feet"):
        T.bracing_force(20.0, 0.8, feet=2)


def test_torques_are_the_moments_of_the_wall_force_about_each_joint_axis():
    f = T.bracing_force(20.0, 0.8)
    for forward, height in [(0.25, -0.3), (0.1, -0.2), (0.3, 0.0)]:
        q = T.leg_angles(forward, height)
        pos, _, foot = T.joint_frames(q)
        tau = T.bracing_torques(q, f)
        for k, name in enumerate(T.LEG_JOINTS):
            r = foot - pos[name]
            if k == 0:  # collar, axis x: moment_x = r_y f_z - r_z f_y
                moment = r[1] * f[2] - r[2] * f[1]
            else:  # hip and knee, axis y (collar at zero): moment_y = r_z f_x - r_x f_z
                moment = r[2] * f[0] - r[0] * f[2]
            assert tau[k] == pytest.approx(-moment, abs=1e-9)  # the motor cancels the wall's moment


def test_hip_torque_vanishes_where_the_wall_force_points_at_the_hip():
    f = T.bracing_force(20.0, 0.8)
    # Along the force's line through the hip axis: the foot 0.3 m ahead goes 0.3 * 49.05 / 61.3125 = 0.24 m low.
    forward = 0.3
    q = T.leg_angles(forward, -forward * f[2] / -f[0])
    assert T.bracing_torques(q, f)[1] == pytest.approx(0.0, abs=1e-9)


def test_curve_c_stays_near_the_papers_10_nm_over_the_chimney_distances():
    tmap = T.torque_map(distances=np.linspace(0.05, 0.25, 5), heights=np.linspace(-0.45, 0.0, 91))
    rows = tmap.curve()
    assert [r["wall_distance"] for r in rows] == pytest.approx([0.05, 0.10, 0.15, 0.20, 0.25])
    for r in rows:
        column = tmap.tau_max[:, list(tmap.wall_distance).index(r["wall_distance"])]
        assert r["tau_max"] == pytest.approx(np.nanmin(column))
        assert 5.0 < r["tau_max"] < 12.0  # paper: "remains around 10 Nm"
        assert r["foot_height"] < 0.0


def test_command_writes_the_map_and_the_curve(tmp_path, capsys):
    assert T.main(["--out", str(tmp_path)]) == 0
    assert (tmp_path / "torque_map.png").stat().st_size > 10_000
    lines = (tmp_path / "torque_curve.csv").read_text().splitlines()
    assert lines[0] == "wall_distance,foot_height,tau_max,collar,hip,knee" and len(lines) > 50
    assert "paper: about 10 N m" in capsys.readouterr().out
    assert T.main(["--out", str(tmp_path), "--feet", "3"]) == 0  # beside the four-foot files, not over them
    assert (tmp_path / "torque_map_3feet.png").is_file() and (tmp_path / "torque_curve_3feet.csv").is_file()
    assert "the foot alone on its wall: normal 122.6 N, friction 98.1 N" in capsys.readouterr().out
