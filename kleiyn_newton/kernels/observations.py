"""Observation assembly (paper, "Observation Definition"), with optional uniform noise per block.

Actor (``policy`` group, 32 + commands): omega (3, front-body angular velocity in its frame, the IMU), g (3, gravity
direction in that frame), theta (13), theta_dot (13), commands (v_z_ref for climbing; v_x, v_y, omega_z walking).
Critic (``critic`` group, 58 privileged values; the critic reads the actor's group too): d (1, distance from the
front body to the nearest wall), n (3, that wall's normal in the front-body frame), tau (13), p (3, waist position:
x, y from the cell centre, z above the floor), q (4, mean orientation of the two body links, x y z w), p_dot (3),
omega (3, world frame), rho (4, foot friction), m (18, link masses), f_ext (3) and tau_ext (3) on the front body.
The layouts are ``kleiyn_newton.env.POLICY_LAYOUT`` / ``CRITIC_LAYOUT``."""

from __future__ import annotations

import warp as wp

from kleiyn_newton.kernels.randomization import SALT_NOISE, stream
from kleiyn_newton.kernels.state import NUM_FEET, NUM_SLOTS


@wp.func
def put3(obs: wp.array2d[float], w: int, at: int, v: wp.vec3, noise: float, rng: wp.uint32) -> wp.uint32:
    for i in range(3):
        obs[w, at + i] = v[i] + noise * wp.randf(rng, -1.0, 1.0)
    return rng


@wp.kernel
def observations(
    ang_vel_b: wp.array[wp.vec3],
    gravity_b: wp.array[wp.vec3],
    joint_pos: wp.array2d[float],
    joint_vel: wp.array2d[float],
    command: wp.array2d[float],
    num_commands: int,
    wall_dist: wp.array[float],
    wall_normal_b: wp.array[wp.vec3],
    torque: wp.array2d[float],
    base_pos: wp.array[wp.vec3],
    base_quat: wp.array[wp.quat],
    base_vel: wp.array[wp.vec3],
    ang_vel_w: wp.array[wp.vec3],
    foot_friction: wp.array2d[float],
    body_mass: wp.array[float],
    bodies_per_world: int,
    wrench: wp.array[wp.spatial_vector],
    noise_ang_vel: float,
    noise_gravity: float,
    noise_joint_pos: float,
    noise_joint_vel: float,
    noise_critic: float,
    seed: int,
    global_step: wp.array[int],
    policy: wp.array2d[float],
    critic: wp.array2d[float],
):
    w = wp.tid()
    rng = stream(seed, w, global_step[0], SALT_NOISE)
    # -- actor --
    rng = put3(policy, w, 0, ang_vel_b[w], noise_ang_vel, rng)
    rng = put3(policy, w, 3, gravity_b[w], noise_gravity, rng)
    for j in range(NUM_SLOTS):
        policy[w, 6 + j] = joint_pos[w, j] + noise_joint_pos * wp.randf(rng, -1.0, 1.0)
        policy[w, 6 + NUM_SLOTS + j] = joint_vel[w, j] + noise_joint_vel * wp.randf(rng, -1.0, 1.0)
    for k in range(num_commands):
        policy[w, 6 + 2 * NUM_SLOTS + k] = command[w, k]
    # -- critic (privileged) --
    c = noise_critic
    critic[w, 0] = wall_dist[w] + c * wp.randf(rng, -1.0, 1.0)
    rng = put3(critic, w, 1, wall_normal_b[w], c, rng)
    for j in range(NUM_SLOTS):
        critic[w, 4 + j] = torque[w, j] + c * wp.randf(rng, -1.0, 1.0)
    at = 4 + NUM_SLOTS
    rng = put3(critic, w, at, base_pos[w], c, rng)
    q = base_quat[w]
    for i in range(4):
        critic[w, at + 3 + i] = q[i] + c * wp.randf(rng, -1.0, 1.0)
    rng = put3(critic, w, at + 7, base_vel[w], c, rng)
    rng = put3(critic, w, at + 10, ang_vel_w[w], c, rng)
    at = at + 13
    for k in range(NUM_FEET):
        critic[w, at + k] = foot_friction[w, k] + c * wp.randf(rng, -1.0, 1.0)
    at = at + NUM_FEET
    for b in range(bodies_per_world):
        critic[w, at + b] = body_mass[w * bodies_per_world + b] + c * wp.randf(rng, -1.0, 1.0)
    at = at + bodies_per_world
    f = wrench[w]
    for i in range(6):
        critic[w, at + i] = f[i] + c * wp.randf(rng, -1.0, 1.0)
