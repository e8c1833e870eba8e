"""Control: policy actions to PD targets, and the PD law with each motor's torque-speed limit, per physics substep.

Joint arrays indexed ``[world, joint]`` use the model's actuated-joint order (``RobotIndex.joint_names``); a joint's
coordinate in ``joint_q`` is ``world * coords_per_world + 7 + joint`` and its DOF in ``joint_qd`` / ``joint_f`` is
``world * dofs_per_world + 6 + joint`` (after the floating base).
"""

from __future__ import annotations

import warp as wp

ROOT_COORDS = 7
ROOT_DOFS = 6


@wp.kernel
def actions_to_targets(
    actions: wp.array2d[float],
    default_pos: wp.array[float],
    lower: wp.array[float],
    upper: wp.array[float],
    scale: float,
    clip: float,
    clipped: wp.array2d[float],
    targets: wp.array2d[float],
):
    """target = default + scale * clip(action), kept inside the joint's range (beyond it PD only burns torque)."""
    w, j = wp.tid()
    a = wp.clamp(actions[w, j], -clip, clip)
    clipped[w, j] = a
    targets[w, j] = wp.clamp(default_pos[j] + scale * a, lower[j], upper[j])


@wp.func
def motor_torque(tau: float, qd: float, peak: float, no_load_speed: float, speed_limited: int) -> float:
    """Clip a demanded joint torque to what the motor delivers at joint speed ``qd``: the peak torque, falling
    linearly to zero at the no-load speed while the torque drives the joint (tau * qd > 0); braking, the peak."""
    limit = peak
    if speed_limited != 0 and tau * qd > 0.0:
        limit = peak * wp.clamp(1.0 - wp.abs(qd) / no_load_speed, 0.0, 1.0)
    return wp.clamp(tau, -limit, limit)


@wp.kernel
def pd_torques(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    targets: wp.array2d[float],
    kp: wp.array[float],
    kd: wp.array[float],
    peak: wp.array[float],
    no_load_speed: wp.array[float],
    speed_limited: int,
    coords_per_world: int,
    dofs_per_world: int,
    inv_substeps: float,
    joint_f: wp.array[float],
    torque_mean: wp.array2d[float],
):
    """The motor drivers' position loop, evaluated every physics substep; accumulates the control period's mean."""
    w, j = wp.tid()
    q = joint_q[w * coords_per_world + ROOT_COORDS + j]
    qd = joint_qd[w * dofs_per_world + ROOT_DOFS + j]
    tau = motor_torque(kp[j] * (targets[w, j] - q) - kd[j] * qd, qd, peak[j], no_load_speed[j], speed_limited)
    joint_f[w * dofs_per_world + ROOT_DOFS + j] = tau
    torque_mean[w, j] = torque_mean[w, j] + tau * inv_substeps


@wp.kernel
def apply_body_wrench(
    wrench: wp.array[wp.spatial_vector],
    body: int,
    bodies_per_world: int,
    body_f: wp.array[wp.spatial_vector],
):
    """The external force and torque (world frame, at the centre of mass) on one body of every world; body_f is
    cleared before every substep, so this runs every substep."""
    w = wp.tid()
    body_f[w * bodies_per_world + body] = wrench[w]
