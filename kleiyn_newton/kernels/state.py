"""The robot's task-level state, derived once per control step from Newton's state: what rewards, terminations,
curriculum and observations read. Joint arrays here use the spec's 13 joint slots (``robot.JOINT_NAMES``); a slot
whose joint the model lacks (the locked waist) reads zero."""

from __future__ import annotations

import warp as wp

from kleiyn_newton.kernels.control import ROOT_COORDS, ROOT_DOFS

NUM_SLOTS = 13
NUM_FEET = 4
NO_WALL = 5.0  # [m] wall distance reported where a terrain has no walls


@wp.func
def yaw_of(q: wp.quat) -> float:
    """Yaw (rotation about z) of a quaternion (x, y, z, w), ZYX Euler convention."""
    return wp.atan2(2.0 * (q[3] * q[2] + q[0] * q[1]), 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]))


@wp.func
def average_quat(a: wp.quat, b: wp.quat) -> wp.quat:
    """Normalised mean of two nearby orientations (the paper's robot orientation: mean of the two body links)."""
    if wp.dot(a, b) < 0.0:
        b = -b
    return wp.normalize(a + b)


@wp.kernel
def robot_state(
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    body_com: wp.array[wp.vec3],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    joint_torque: wp.array2d[float],
    bodies_per_world: int,
    coords_per_world: int,
    dofs_per_world: int,
    front: int,
    back: int,
    feet: wp.array[int],
    slot_joint: wp.array[int],
    cell: wp.array[int],
    cell_origin: wp.array[wp.vec3],
    cell_wall_half: wp.array[float],
    dt: float,
    update_acc: int,
    # outputs
    base_pos: wp.array[wp.vec3],
    base_vel: wp.array[wp.vec3],
    base_quat: wp.array[wp.quat],
    gravity_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    ang_vel_w: wp.array[wp.vec3],
    lin_vel_b: wp.array[wp.vec3],
    yaw: wp.array[float],
    joint_pos: wp.array2d[float],
    joint_vel: wp.array2d[float],
    joint_acc: wp.array2d[float],
    last_joint_vel: wp.array2d[float],
    torque: wp.array2d[float],
    foot_z: wp.array2d[float],
    wall_dist: wp.array[float],
    wall_normal_b: wp.array[wp.vec3],
):
    """``update_acc`` 1: after physics (joint_acc from the previous step's velocity); 0: after resets (only
    remembers the velocity for the next step's acceleration)."""
    w = wp.tid()
    f = w * bodies_per_world + front
    xf = body_q[f]
    pf = wp.transform_get_translation(xf)
    qf = wp.transform_get_rotation(xf)
    qb = wp.transform_get_rotation(body_q[w * bodies_per_world + back])
    tw = body_qd[f]
    v_com = wp.vec3(tw[0], tw[1], tw[2])
    omega = wp.vec3(tw[3], tw[4], tw[5])
    # The front body's frame origin is the waist (robot position p); body_qd holds its centre-of-mass velocity.
    v_waist = v_com - wp.cross(omega, wp.quat_rotate(qf, body_com[front]))
    c = cell[w]
    o = cell_origin[c]
    base_pos[w] = wp.vec3(pf[0] - o[0], pf[1] - o[1], pf[2])
    base_vel[w] = v_waist
    q = average_quat(qf, qb)
    base_quat[w] = q
    gravity_b[w] = wp.quat_rotate_inv(qf, wp.vec3(0.0, 0.0, -1.0))  # the IMU sits in the front body
    ang_vel_b[w] = wp.quat_rotate_inv(qf, omega)
    ang_vel_w[w] = omega
    lin_vel_b[w] = wp.quat_rotate_inv(qf, v_waist)
    yaw[w] = yaw_of(q)
    for s in range(NUM_SLOTS):
        j = slot_joint[s]
        pos = float(0.0)
        vel = float(0.0)
        tau = float(0.0)
        if j >= 0:
            pos = joint_q[w * coords_per_world + ROOT_COORDS + j]
            vel = joint_qd[w * dofs_per_world + ROOT_DOFS + j]
            tau = joint_torque[w, j]
        joint_pos[w, s] = pos
        joint_vel[w, s] = vel
        torque[w, s] = tau
        if update_acc != 0:
            joint_acc[w, s] = (vel - last_joint_vel[w, s]) / dt
        else:
            last_joint_vel[w, s] = vel
    for k in range(NUM_FEET):
        foot_z[w, k] = wp.transform_get_translation(body_q[w * bodies_per_world + feet[k]])[2]
    # Nearest wall seen from the front body's centre of mass: the vertical wall planes x = origin +- half width.
    half = cell_wall_half[c]
    if half > 0.0:
        x = wp.transform_point(xf, body_com[front])[0] - o[0]
        d_left = x + half
        d_right = half - x
        n = wp.vec3(1.0, 0.0, 0.0)  # the -x wall's surface faces +x
        d = d_left
        if d_right < d_left:
            n = wp.vec3(-1.0, 0.0, 0.0)
            d = d_right
        wall_dist[w] = d
        wall_normal_b[w] = wp.quat_rotate_inv(qf, n)
    else:
        wall_dist[w] = NO_WALL
        wall_normal_b[w] = wp.vec3(0.0, 0.0, 0.0)
