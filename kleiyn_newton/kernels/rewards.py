"""Reward terms, one ``@wp.func`` each, and one kernel per task that evaluates them, weights and sums them, and
accumulates per-term episode sums for logging.

Each kernel writes a term's raw value (before weighting) to ``raw[w, k]`` and its weighted value to
``weighted[w, k]`` (weight * value, times the control period where ``dt_scale`` is the period), in the order of
``CLIMB_TERMS`` / ``WALK_TERMS``. Worlds flagged ``invalid`` (a non-finite state, about to be reset) get zero.

Contact forces come as ``contact_force[w * CONTACT_BODIES + k]`` (world frame): k < 6 are the paper's penalised
links P (front body, back body, four scapulae), k >= 6 the four feet.
"""

from __future__ import annotations

import warp as wp

from kleiyn_newton.kernels.state import NUM_FEET, NUM_SLOTS

CLIMB_TERMS = (
    "tracking_velocity",
    "collision",
    "climb_high",
    "termination",
    "orientation",
    "rated_torques",
    "dof_acc",
    "dof_vel",
    "dof_pos_limits",
    "dof_vel_limits",
    "torque_limits",
    "center",
    "yaw",
    "collar_angles",
    "low_foot",
    "base_height",
)
WALK_TERMS = (
    "tracking_lin_vel",
    "tracking_ang_vel",
    "lin_vel_z",
    "ang_vel_xy",
    "orientation",
    "rated_torques",
    "dof_acc",
    "action_rate",
    "collision",
    "feet_air_time",
    "stumble",
    "dof_pos_limits",
    "termination",
)
PENALIZED = 6  # contact-force rows per world for the links in P
CONTACT_BODIES = PENALIZED + NUM_FEET
CONTACT_THRESHOLD = 0.1  # [N], the paper's |f_contact| > 0.1
LOW_FOOT_MIN_Z = 1e-3  # [m] guard of log(z_foot / h) for a foot at or below the floor
STUMBLE_RATIO = 5.0  # legged_gym's: a foot whose horizontal contact force exceeds this times the vertical one


# -- terms --------------------------------------------------------------------------------------------------------


@wp.func
def tracking_kernel(x: float, sigma: float) -> float:
    """The paper's f(x, sigma) = exp(-x^2 / sigma) - 0.6 x^2."""
    return wp.exp(-x * x / sigma) - 0.6 * x * x


@wp.func
def tracking_velocity(vel: wp.vec3, v_ref: float, sigma: float) -> float:
    """f((p_dot_z - v_z_ref)^2 + p_dot_x^2, sigma): climb at the commanded speed without drifting between walls."""
    dz = vel[2] - v_ref
    return tracking_kernel(dz * dz + vel[0] * vel[0], sigma)


@wp.func
def contact_count(contact_force: wp.array[wp.vec3], w: int, first: int, count: int) -> float:
    """Number of the given contact rows whose force magnitude exceeds the paper's 0.1 N."""
    n = float(0.0)
    for k in range(count):
        if wp.length(contact_force[w * CONTACT_BODIES + first + k]) > CONTACT_THRESHOLD:
            n += 1.0
    return n


@wp.func
def stumble(contact_force: wp.array[wp.vec3], w: int) -> float:
    """legged_gym's stumble: 1 if any foot pushes against a vertical surface (a riser's face: its contact force is
    mostly horizontal, |f_xy| > STUMBLE_RATIO |f_z|), else 0."""
    hit = float(0.0)
    for k in range(NUM_FEET):
        f = contact_force[w * CONTACT_BODIES + PENALIZED + k]
        if wp.sqrt(f[0] * f[0] + f[1] * f[1]) > STUMBLE_RATIO * wp.abs(f[2]):
            hit = 1.0
    return hit


@wp.func
def above(value: float, threshold: float) -> float:
    return wp.where(value > threshold, 1.0, 0.0)


@wp.func
def tilt(g: wp.vec3) -> float:
    """g_x^2 + g_y^2 of the gravity direction in the body frame: zero when level."""
    return g[0] * g[0] + g[1] * g[1]


@wp.func
def rated_torques(tau: wp.array2d[float], rated: wp.array[float], w: int) -> float:
    """Sum over joints of (tau / tau_rated)^2 (the paper writes tau / tau_rate; squared so both signs cost)."""
    s = float(0.0)
    for j in range(NUM_SLOTS):
        r = tau[w, j] / rated[j]
        s += r * r
    return s


@wp.func
def squared_norm(x: wp.array2d[float], w: int) -> float:
    s = float(0.0)
    for j in range(NUM_SLOTS):
        s += x[w, j] * x[w, j]
    return s


@wp.func
def excess_norm(x: wp.array2d[float], w: int, lo: wp.array[float], hi: wp.array[float]) -> float:
    """||x - clip(x, lo, hi)||: Euclidean norm of how far each joint value lies outside its soft band."""
    s = float(0.0)
    for j in range(NUM_SLOTS):
        e = x[w, j] - wp.clamp(x[w, j], lo[j], hi[j])
        s += e * e
    return wp.sqrt(s)


@wp.func
def collar_angles(pos: wp.array2d[float], w: int, collars: wp.array[int]) -> float:
    s = float(0.0)
    for k in range(NUM_FEET):
        a = pos[w, collars[k]]
        s += a * a
    return s


@wp.func
def low_foot(foot_z: wp.array2d[float], w: int, height: float) -> float:
    """Sum over legs of log(z_foot / height), z_foot guarded at 1 mm."""
    s = float(0.0)
    for k in range(NUM_FEET):
        s += wp.log(wp.max(foot_z[w, k], LOW_FOOT_MIN_Z) / height)
    return s


@wp.func
def base_height(z: float, target: float) -> float:
    """(p_z - target) + 9 min(p_z - target, 0): rising pays, sinking below the target costs ten times as much."""
    e = z - target
    return e + 9.0 * wp.min(e, 0.0)


@wp.func
def exp_tracking(err2: float, sigma: float) -> float:
    return wp.exp(-err2 / sigma)


@wp.func
def action_rate(a: wp.array2d[float], prev: wp.array2d[float], w: int, n: int) -> float:
    s = float(0.0)
    for j in range(n):
        d = a[w, j] - prev[w, j]
        s += d * d
    return s


# -- task kernels ---------------------------------------------------------------------------------------------------


@wp.func
def store(raw: wp.array2d[float], weighted: wp.array2d[float], sums: wp.array2d[float], w: int, k: int,
          value: float, weight: float, scale: float, valid: float) -> float:
    r = wp.where(valid > 0.5, value, 0.0)  # not value * valid: NaN * 0 is NaN
    v = r * weight * scale
    raw[w, k] = r
    weighted[w, k] = v
    sums[w, k] = sums[w, k] + v
    return v


@wp.kernel
def climb_rewards(
    base_pos: wp.array[wp.vec3],
    base_vel: wp.array[wp.vec3],
    gravity_b: wp.array[wp.vec3],
    yaw: wp.array[float],
    joint_pos: wp.array2d[float],
    joint_vel: wp.array2d[float],
    joint_acc: wp.array2d[float],
    torque: wp.array2d[float],
    foot_z: wp.array2d[float],
    contact_force: wp.array[wp.vec3],
    command: wp.array2d[float],
    fell: wp.array[int],
    invalid: wp.array[int],
    pos_lo: wp.array[float],
    pos_hi: wp.array[float],
    vel_lo: wp.array[float],
    vel_hi: wp.array[float],
    tau_lo: wp.array[float],
    tau_hi: wp.array[float],
    rated: wp.array[float],
    collars: wp.array[int],
    weights: wp.array[float],
    dt_scale: float,
    sigma: float,
    success_height: float,
    low_foot_height: float,
    base_height_target: float,
    raw: wp.array2d[float],
    weighted: wp.array2d[float],
    episode_sums: wp.array2d[float],
    reward: wp.array[float],
):
    w = wp.tid()
    ok = wp.where(invalid[w] != 0, 0.0, 1.0)
    p = base_pos[w]
    r = float(0.0)
    r += store(raw, weighted, episode_sums, w, 0, tracking_velocity(base_vel[w], command[w, 0], sigma), weights[0], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 1, contact_count(contact_force, w, 0, PENALIZED), weights[1], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 2, above(p[2], success_height), weights[2], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 3, float(fell[w]), weights[3], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 4, tilt(gravity_b[w]), weights[4], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 5, rated_torques(torque, rated, w), weights[5], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 6, squared_norm(joint_acc, w), weights[6], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 7, squared_norm(joint_vel, w), weights[7], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 8, excess_norm(joint_pos, w, pos_lo, pos_hi), weights[8], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 9, excess_norm(joint_vel, w, vel_lo, vel_hi), weights[9], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 10, excess_norm(torque, w, tau_lo, tau_hi), weights[10], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 11, p[1] * p[1], weights[11], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 12, yaw[w] * yaw[w], weights[12], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 13, collar_angles(joint_pos, w, collars), weights[13], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 14, low_foot(foot_z, w, low_foot_height), weights[14], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 15, base_height(p[2], base_height_target), weights[15], dt_scale, ok)
    reward[w] = r


@wp.kernel
def walk_rewards(
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    gravity_b: wp.array[wp.vec3],
    joint_pos: wp.array2d[float],
    joint_acc: wp.array2d[float],
    torque: wp.array2d[float],
    actions: wp.array2d[float],
    last_actions: wp.array2d[float],
    num_actions: int,
    contact_force: wp.array[wp.vec3],
    landing_air_time: wp.array2d[float],
    first_contact: wp.array2d[int],
    command: wp.array2d[float],
    fell: wp.array[int],
    invalid: wp.array[int],
    pos_lo: wp.array[float],
    pos_hi: wp.array[float],
    rated: wp.array[float],
    weights: wp.array[float],
    dt_scale: float,
    sigma: float,
    air_time_target: float,
    raw: wp.array2d[float],
    weighted: wp.array2d[float],
    episode_sums: wp.array2d[float],
    reward: wp.array[float],
):
    w = wp.tid()
    ok = wp.where(invalid[w] != 0, 0.0, 1.0)
    v = lin_vel_b[w]
    om = ang_vel_b[w]
    ex = command[w, 0] - v[0]
    ey = command[w, 1] - v[1]
    ez = command[w, 2] - om[2]
    # Feet: reward air time at touchdown (legged_gym), only while asked to move.
    air = float(0.0)
    for k in range(NUM_FEET):
        if first_contact[w, k] != 0:
            air += landing_air_time[w, k] - air_time_target
    moving = wp.where(command[w, 0] * command[w, 0] + command[w, 1] * command[w, 1] > 0.01, 1.0, 0.0)
    r = float(0.0)
    r += store(raw, weighted, episode_sums, w, 0, exp_tracking(ex * ex + ey * ey, sigma), weights[0], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 1, exp_tracking(ez * ez, sigma), weights[1], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 2, v[2] * v[2], weights[2], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 3, om[0] * om[0] + om[1] * om[1], weights[3], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 4, tilt(gravity_b[w]), weights[4], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 5, rated_torques(torque, rated, w), weights[5], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 6, squared_norm(joint_acc, w), weights[6], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 7, action_rate(actions, last_actions, w, num_actions), weights[7], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 8, contact_count(contact_force, w, 0, PENALIZED), weights[8], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 9, air * moving, weights[9], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 10, stumble(contact_force, w), weights[10], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 11, excess_norm(joint_pos, w, pos_lo, pos_hi), weights[11], dt_scale, ok)
    r += store(raw, weighted, episode_sums, w, 12, float(fell[w]), weights[12], dt_scale, ok)
    reward[w] = r


@wp.kernel
def clip_to_positive(weighted: wp.array2d[float], termination: int, reward: wp.array[float]):
    """legged_gym's only_positive_rewards: the step's reward without the termination term is clipped at zero, then
    the termination term is added back (``termination`` < 0: no such term, the whole reward is clipped)."""
    w = wp.tid()
    t = float(0.0)
    if termination >= 0:
        t = weighted[w, termination]
    reward[w] = wp.max(reward[w] - t, 0.0) + t


@wp.kernel
def ramp_penalties(
    base: wp.array[float],
    termination: int,
    global_step: wp.array[int],
    start: float,
    ramp_steps: int,
    weights: wp.array[float],
):
    """A reward curriculum: every penalty (a negative weight other than the termination term's) is scaled from
    ``start`` up to 1 linearly over the first ``ramp_steps`` control steps; the other weights stay as given."""
    k = wp.tid()
    wk = base[k]
    if wk < 0.0 and k != termination:
        frac = wp.min(float(global_step[0]) / float(ramp_steps), 1.0)
        wk = wk * (start + (1.0 - start) * frac)
    weights[k] = wk


@wp.kernel
def feet_air_time(
    contact_force: wp.array[wp.vec3],
    dt: float,
    air_time: wp.array2d[float],
    landing_air_time: wp.array2d[float],
    first_contact: wp.array2d[int],
):
    """Per foot: seconds since it left the ground; ``first_contact`` flags the step it lands, with the time it was
    airborne in ``landing_air_time`` (legged_gym's feet-air-time term)."""
    w, k = wp.tid()
    touching = wp.length(contact_force[w * CONTACT_BODIES + PENALIZED + k]) > 1.0
    t = air_time[w, k] + dt
    first = 0
    if touching and air_time[w, k] > 0.0:
        first = 1
    first_contact[w, k] = first
    landing_air_time[w, k] = t
    air_time[w, k] = wp.where(touching, 0.0, t)
