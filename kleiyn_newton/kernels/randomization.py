"""Domain randomisation and commands: per-world physical parameters (drawn when the environment is built), velocity
pushes, the external wrench on the front body, and command sampling (during episodes, inside the step graph).

Random streams: ``wp.rand_init(seed, offset)`` with an offset made of the world, the global step and a salt per use,
so every kernel draws independent numbers and a run is reproducible from its seed."""

from __future__ import annotations

import warp as wp

from kleiyn_newton.kernels.control import ROOT_DOFS

SALT_LINKS, SALT_FEET, SALT_PUSH, SALT_WRENCH, SALT_COMMAND, SALT_NOISE = 1, 2, 3, 4, 5, 6


@wp.func
def stream(seed: int, world: int, step: int, salt: int) -> wp.uint32:
    return wp.rand_init(seed, (step * 65537 + world) * 8 + salt)


@wp.kernel
def randomize_links(
    seed: int,
    bodies_per_world: int,
    mass0: wp.array[float],
    inertia0: wp.array[wp.mat33],
    mass_range: wp.vec2,
    inertia_range: wp.vec2,
    body_mass: wp.array[float],
    body_inv_mass: wp.array[float],
    body_inertia: wp.array[wp.mat33],
    body_inv_inertia: wp.array[wp.mat33],
):
    """Scale every link's mass by U(mass_range) and its inertia by the same factor times U(inertia_range)."""
    w, b = wp.tid()
    rng = stream(seed, w * bodies_per_world + b, 0, SALT_LINKS)
    s = wp.randf(rng, mass_range[0], mass_range[1])
    si = wp.randf(rng, inertia_range[0], inertia_range[1])
    i = w * bodies_per_world + b
    m = mass0[b] * s
    body_mass[i] = m
    body_inv_mass[i] = 1.0 / m
    inertia = inertia0[b] * (s * si)
    body_inertia[i] = inertia
    body_inv_inertia[i] = wp.inverse(inertia)


@wp.kernel
def randomize_feet(
    seed: int,
    foot_shape: wp.array2d[int],
    friction_range: wp.vec2,
    shape_mu: wp.array[float],
    foot_friction: wp.array2d[float],
):
    """Each foot's friction coefficient U(friction_range); feet have contact priority, so theirs is the one used."""
    w, k = wp.tid()
    rng = stream(seed, w * 4 + k, 0, SALT_FEET)
    mu = wp.randf(rng, friction_range[0], friction_range[1])
    shape_mu[foot_shape[w, k]] = mu
    foot_friction[w, k] = mu


@wp.kernel
def push_robots(
    seed: int,
    global_step: wp.array[int],
    episode_length: wp.array[int],
    interval: int,
    speed_range: wp.vec2,
    dofs_per_world: int,
    joint_qd: wp.array[float],
):
    """Every ``interval`` steps of a world's episode, add a velocity of U(speed_range) m/s in a random direction to
    its floating base (the front body, and with it the robot)."""
    w = wp.tid()
    n = episode_length[w]
    if interval <= 0 or n == 0 or n % interval != 0:
        return
    rng = stream(seed, w, global_step[0], SALT_PUSH)
    d = wp.normalize(wp.vec3(wp.randn(rng), wp.randn(rng), wp.randn(rng)))
    v = d * wp.randf(rng, speed_range[0], speed_range[1])
    for i in range(3):
        joint_qd[w * dofs_per_world + i] = joint_qd[w * dofs_per_world + i] + v[i]


@wp.kernel
def sample_wrench(
    seed: int,
    global_step: wp.array[int],
    episode_length: wp.array[int],
    interval: int,
    force: float,
    torque: float,
    wrench: wp.array[wp.spatial_vector],
):
    """A new random external force (|f_i| <= force) and torque (|t_i| <= torque) at the start of an episode and every
    ``interval`` steps; applied every substep until the next draw (continuous, piecewise constant)."""
    w = wp.tid()
    n = episode_length[w]
    if interval <= 0 or n % interval != 0:
        return
    rng = stream(seed, w, global_step[0], SALT_WRENCH)
    wrench[w] = wp.spatial_vector(
        wp.randf(rng, -force, force), wp.randf(rng, -force, force), wp.randf(rng, -force, force),
        wp.randf(rng, -torque, torque), wp.randf(rng, -torque, torque), wp.randf(rng, -torque, torque),
    )


@wp.kernel
def sample_commands(
    seed: int,
    global_step: wp.array[int],
    episode_length: wp.array[int],
    interval: int,
    low: wp.array[float],
    high: wp.array[float],
    num_commands: int,
    min_planar: float,
    heading_on: int,
    command: wp.array2d[float],
    heading: wp.array[float],
):
    """Commands U(low, high) per component at the start of an episode and every ``interval`` steps; a planar
    velocity command (components 0, 1) shorter than ``min_planar`` becomes zero (stand still). ``heading_on``: a
    heading U(-pi, pi) too, which steer_to_heading turns into the yaw-rate command."""
    w = wp.tid()
    n = episode_length[w]
    if n % interval != 0:
        return
    rng = stream(seed, w, global_step[0], SALT_COMMAND)
    for k in range(num_commands):
        command[w, k] = wp.randf(rng, low[k], high[k])
    if min_planar > 0.0 and num_commands >= 2:
        if command[w, 0] * command[w, 0] + command[w, 1] * command[w, 1] < min_planar * min_planar:
            command[w, 0] = 0.0
            command[w, 1] = 0.0
    if heading_on != 0:
        heading[w] = wp.randf(rng, -wp.pi, wp.pi)


@wp.kernel
def steer_to_heading(
    heading: wp.array[float],
    yaw: wp.array[float],
    gain: float,
    low: wp.array[float],
    high: wp.array[float],
    command: wp.array2d[float],
):
    """legged_gym's heading command: the yaw-rate command (component 2) gain * (heading - yaw), the angle wrapped to
    [-pi, pi), within its range."""
    w = wp.tid()
    error = heading[w] - yaw[w]
    error = error - 2.0 * wp.pi * wp.floor((error + wp.pi) / (2.0 * wp.pi))
    command[w, 2] = wp.clamp(gain * error, low[2], high[2])
