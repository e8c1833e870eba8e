"""Newton worlds of the robot on the CPU device: standing, joint directions, kinematics, free fall, index maps."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from kleiyn_newton import robot
from kleiyn_newton.world import RobotIndex, World, resolve_device
from reference import quat_rotate, spec_fk, to_frame

G = 9.81


def test_index_maps_name_the_spec(standing_run):
    idx: RobotIndex = standing_run["world"].index
    assert idx.joint_names == robot.JOINT_NAMES
    assert idx.link_names == robot.LINK_NAMES
    assert idx.coords_per_world == 20 and idx.dofs_per_world == 19 and idx.bodies_per_world == 18
    assert [idx.link_names[b] for b in idx.foot_bodies] == ["FL_foot", "FR_foot", "BL_foot", "BR_foot"]
    assert [idx.link_names[b] for b in idx.contact_penalized_bodies] == [
        "front_body", "back_body", "FL_scapula", "FR_scapula", "BL_scapula", "BR_scapula",
    ]  # fmt: skip
    assert [idx.joint_names[j] for j in idx.leg_joints[2]] == ["BL_collar", "BL_hip", "BL_knee"]
    assert idx.spec_joint_dof == tuple(range(13))
    model = standing_run["world"].model
    shape_body = model.shape_body.numpy()
    first = int(np.flatnonzero(model.shape_world.numpy() == 1)[0])  # world 1's shapes repeat world 0's layout
    for leg, s in zip(robot.LEGS, idx.foot_shapes):
        assert model.body_label[shape_body[first + s]].endswith(f"{leg}_foot")


def test_default_pose_matches_numpy_forward_kinematics(standing_run):
    world = standing_run["world"]
    model = world.model
    state = model.state()
    import newton

    newton.eval_fk(model, model.joint_q, model.joint_qd, state)
    body_q = state.body_q.numpy()[: world.index.bodies_per_world]
    ref = spec_fk(robot.SPEC, dict(zip(robot.JOINT_NAMES, robot.DEFAULT_JOINT_POS)), (0, 0, robot.STANDING_HEIGHT))
    for i, name in enumerate(world.index.link_names):
        np.testing.assert_allclose(body_q[i, :3], ref[name], atol=1e-5, err_msg=name)
    # Standing pose: every foot straight below its hip, touching the floor; all knees point towards the waist.
    for leg in robot.LEGS:
        foot, knee, hip = ref[f"{leg}_foot"], ref[f"{leg}_calf"], ref[f"{leg}_thigh"]
        assert foot[2] == pytest.approx(robot.FOOT_RADIUS, abs=1e-6)
        assert foot[0] == pytest.approx(hip[0], abs=1e-4)
        assert abs(knee[0]) < abs(hip[0]) - 0.1


def test_standing_holds_height_and_upright(standing_run):
    q, bq = standing_run["joint_q"], standing_run["body_q"]
    assert np.isfinite(q).all() and np.isfinite(bq).all()
    z = q[:, :, 2]
    assert np.all(np.abs(z - 0.40) <= 0.03), f"base height range {z.min():.4f}..{z.max():.4f}"
    # Both body links stay level: gravity seen in each body frame points along its -z.
    for body in (0, standing_run["world"].index.body("back_body")):
        g_body = quat_rotate(_conj(bq[:, :, body, 3:]), np.array([0.0, 0.0, -1.0]))
        assert np.all(g_body[..., 2] < -0.99)
    # Settled: no drift over the last second.
    assert np.abs(q[-1] - q[len(q) // 2]).max() < 5e-3


def _conj(q):
    q = q.copy()
    q[..., :3] *= -1.0
    return q


def test_waist_holds_under_body_weight(standing_run):
    world = standing_run["world"]
    w = world.index.joint("waist")
    q_waist = standing_run["joint_q"][:, :, RobotIndex.ROOT_COORDS + w]
    qd_waist = standing_run["joint_qd"][:, :, RobotIndex.ROOT_DOFS + w]
    tau_waist = standing_run["torque"][:, :, RobotIndex.ROOT_DOFS + w]
    assert np.abs(q_waist).max() < 0.03  # rad, default 0
    assert np.abs(qd_waist[-10:]).max() < 1e-2
    assert np.abs(tau_waist).max() < robot.AK10_9.peak_torque
    # Settled, the torque it applies is the PD law's for the sag it shows: the joint carries the load.
    waist = robot.SPEC.joint("waist")
    pd = waist.kp * (waist.default - q_waist[-1]) - waist.kd * qd_waist[-1]
    np.testing.assert_allclose(tau_waist[-1], pd, atol=0.05)
    assert np.abs(tau_waist[-1]).max() > 0.1


@pytest.fixture(scope="module")
def joint_probe():
    """Zero gravity, robot in the air: world i steps joint i's target by +0.2 rad from the standing pose."""
    n = robot.NUM_JOINTS
    world = World(n, "cpu", gravity=0.0)
    idx = world.index
    q = world.model.joint_q.numpy().reshape(n, -1)
    q[:, 2] = 1.0
    world.state_0.joint_q.assign(q.ravel())
    import newton

    newton.eval_fk(world.model, world.state_0.joint_q, world.state_0.joint_qd, world.state_0)
    target = world.control.joint_target_q.numpy().reshape(n, -1)
    for i in range(n):
        target[i, RobotIndex.ROOT_COORDS + i] += 0.2
    world.control.joint_target_q.assign(target.ravel())
    before = world.body_q()
    world.capture()
    for _ in range(50):
        world.step()
    return idx, before, world.body_q(), world.joint_q()


def test_joint_targets_move_the_documented_way(joint_probe):
    idx, before, after, q = joint_probe
    for i, name in enumerate(idx.joint_names):
        # The PD loop reached the stepped target.
        assert q[i, RobotIndex.ROOT_COORDS + i] == pytest.approx(robot.SPEC.joint(name).default + 0.2, abs=0.02)
        # Every other joint stayed at its default.
        others = np.delete(q[i, RobotIndex.ROOT_COORDS :], i)
        np.testing.assert_allclose(others, np.delete(robot.DEFAULT_JOINT_POS, i), atol=0.02)
        if name == "waist":
            # Positive waist raises the back body's far end, seen from the front body ("V" fold).
            far_end = lambda bq: to_frame(bq, 0, bq[idx.body("back_body"), :3] + quat_rotate(  # noqa: E731
                bq[idx.body("back_body"), 3:], np.array([-0.38, 0.0, 0.0])))
            assert far_end(after[i])[2] - far_end(before[i])[2] > 0.05
            continue
        leg, kind = name.split("_")
        body = 0 if leg[0] == "F" else idx.body("back_body")
        foot = idx.body(f"{leg}_foot")
        d = to_frame(after[i], body, after[i, foot, :3]) - to_frame(before[i], body, before[i, foot, :3])
        if kind == "collar":
            assert d[1] > 0.05  # foot towards +y
        elif kind == "hip":
            assert d[0] < -0.05  # foot backwards
        else:
            hip = idx.body(f"{leg}_thigh")
            reach = lambda bq: np.linalg.norm(bq[foot, :3] - bq[hip, :3])  # noqa: E731
            flexes = abs(robot.SPEC.joint(name).default + 0.2) > abs(robot.SPEC.joint(name).default)
            # A knee angle of larger magnitude is a more flexed knee: the foot comes closer to the hip.
            assert (reach(after[i]) < reach(before[i]) - 0.01) if flexes else (reach(after[i]) > reach(before[i]) + 0.01)


def test_free_fall_follows_gravity():
    world = World(1, "cpu")
    q = world.model.joint_q.numpy()
    q[2] = 2.0
    world.state_0.joint_q.assign(q)
    import newton

    newton.eval_fk(world.model, world.state_0.joint_q, world.state_0.joint_qd, world.state_0)
    steps = 15
    for _ in range(steps):
        world.step()
    t = steps * world.sim.control_dt
    drop = 2.0 - world.joint_q()[0, 2]
    # Semi-implicit Euler is off from g t^2 / 2 by g dt t / 2 at most.
    assert drop == pytest.approx(0.5 * G * t * t, abs=G * world.sim.dt * t)
    assert world.joint_qd()[0, 2] == pytest.approx(-G * t, rel=1e-3)


def test_no_waist_variant_keeps_the_torso_rigid():
    world = World(1, "cpu", waist=False)
    idx = world.index
    assert not idx.waist and idx.num_joints == 12
    assert idx.spec_joint_dof[robot.JOINT_NAMES.index("waist")] == -1
    assert [idx.joint_names[j] for j in idx.spec_joint_dof if j >= 0] == [n for n in robot.JOINT_NAMES if n != "waist"]
    world.capture()
    for _ in range(50):
        world.step()
    bq = world.body_q()[0]
    rel = to_frame(bq, 0, bq[idx.body("back_body"), :3] + quat_rotate(bq[idx.body("back_body"), 3:], [-0.38, 0, 0]))
    np.testing.assert_allclose(rel, [-0.38, 0.0, 0.0], atol=1e-3)  # the far end of the back body has not moved
    assert world.joint_q()[0, 2] == pytest.approx(0.40, abs=0.03)


def test_device_choice():
    assert resolve_device("cpu").is_cpu
    assert resolve_device(None) == (wp.get_device("cuda:0") if wp.is_cuda_available() else wp.get_device("cpu"))
    with pytest.raises(ValueError, match="unknown device"):
        resolve_device("tpu:3")
    with pytest.raises(ValueError, match="num_worlds"):
        World(0, "cpu")


@pytest.mark.parametrize("collision", ["meshes", "boxes"])
def test_feet_pressed_on_the_walls_hold_the_robot_up_and_feet_short_of_them_do_not(collision):
    """Chimney climbing rests on this: the PD-held legs pushing outward on 0.90 m walls (r = 0) hold the
    robot's 18 kg by friction, high above the floor; the same pose with the feet short of the walls falls. The
    evaluation terrain's 0.90 m cell: 3 cm roughness on the meshes, and on the boxes' 0.5 m tiles. World 0
    aims its feet 0.10 m beyond the walls (the PD law turns that into the normal force), world 1 keeps them 0.03 m
    away. Both start at rest, level, the waist 1.5 m above the floor."""
    import newton

    from kleiyn_newton import paths
    from kleiyn_newton.assets.terrain import read_cell_table
    from kleiyn_newton.env import cell_box_table

    t = read_cell_table(paths.TERRAINS["climb_eval"])
    p = t.params
    cell = int(np.flatnonzero(np.abs(p["width"] - 0.90) < 1e-6)[0])
    origins = np.tile(t.origins[cell], (2, 1))
    z0 = origins[0, 2] + 1.5 - robot.STANDING_HEIGHT
    origins[:, 2] = z0
    kw = {"terrain": paths.TERRAINS["climb_eval"]} if collision == "meshes" else {
        "cell_boxes": cell_box_table(t, tile=0.5)[[cell, cell]]}
    world = World(2, "cpu", origins=origins, **kw)
    idx = world.index
    coord = lambda name: RobotIndex.ROOT_COORDS + idx.joint(name)  # noqa: E731
    reach = p["width"][cell] / 2 - robot.FOOT_RADIUS - robot.HIP_X  # hip to wall along x, less the foot's radius
    drop = robot.BRACE_DROP  # hip above the foot
    q = world.model.joint_q.numpy().reshape(2, -1)
    q[:, 3:7] = (0.0, 0.0, 0.0, 1.0)
    target = q.copy()
    for w, (start, aim) in enumerate(((0.0, 0.10), (-0.03, -0.03))):
        for leg in robot.LEGS:
            sx = robot.LEG_SIGNS[leg][0]
            for arr, beyond in ((q, start), (target, aim)):
                hip, knee = robot.leg_ik(-(reach + beyond), drop)
                arr[w, coord(f"{leg}_collar")] = 0.0
                arr[w, coord(f"{leg}_hip")] = sx * hip
                arr[w, coord(f"{leg}_knee")] = sx * knee
        q[w, coord("waist")] = target[w, coord("waist")] = 0.0
    world.state_0.joint_q.assign(q.ravel())
    world.state_0.joint_qd.zero_()
    newton.eval_fk(world.model, world.state_0.joint_q, world.state_0.joint_qd, world.state_0)
    world.control.joint_target_q.assign(target.ravel())
    steps = round(3.0 / world.sim.control_dt)
    z = []
    for _ in range(steps):
        world.step()
        z.append(world.joint_q()[:, 2].copy())
    z = np.array(z) - t.origins[cell, 2] + robot.STANDING_HEIGHT  # waist height above the floor
    settled = z[round(0.5 / world.sim.control_dt):, 0]
    assert settled.min() > 1.45 and np.ptp(settled) < 0.01  # braced: no sliding after the first half second
    up = quat_rotate(world.joint_q()[0, 3:7], [0.0, 0.0, 1.0])
    assert up[2] > 0.98  # and level
    assert z[-1, 1] < 0.6  # not braced: down on the floor
