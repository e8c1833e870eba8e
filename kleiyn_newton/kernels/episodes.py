"""Terminations, masked resets, episode bookkeeping and the terrain curriculum, all per world on the device.

A reset writes only the worlds in ``reset``: their coordinates become their (new) cell's spawn pose, velocities
zero; the caller then runs forward kinematics and ``SolverMuJoCo.reset`` with the same mask.
"""

from __future__ import annotations

import warp as wp

from kleiyn_newton.kernels.rewards import CONTACT_BODIES

# Columns of the per-world "last finished episode" table, after the reward terms.
EPISODE_STATS = ("length_s", "success", "fell", "time_out", "invalid", "max_height", "climb_speed", "distance", "level")
CURRICULUM_MODES = {"adaptive": 0, "schedule": 1, "fixed": 2}
EXPLODED = 1.0e3  # |coordinate| [m or rad] or |velocity| beyond this counts as an exploded simulation


@wp.kernel
def terminations(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    coords_per_world: int,
    dofs_per_world: int,
    base_pos: wp.array[wp.vec3],
    gravity_b: wp.array[wp.vec3],
    contact_force: wp.array[wp.vec3],
    max_episode_length: int,
    success_height: float,
    fall_gravity_z: float,
    body_contact_ends: int,
    episode_length: wp.array[int],
    max_height: wp.array[float],
    fell: wp.array[int],
    success: wp.array[int],
    time_out: wp.array[int],
    invalid: wp.array[int],
    done: wp.array[float],
    reset: wp.array[wp.bool],
    reset_world_mask: wp.array[wp.bool],
):
    """One control step's end of episode: ``invalid`` (non-finite or exploded state: reset, nothing else counts),
    ``fell`` (g_z > fall_gravity_z in the body frame, or a body link touching with ``body_contact_ends``),
    ``success`` (waist at ``success_height``; <= 0 disables), ``time_out``."""
    w = wp.tid()
    bad = int(0)
    for i in range(coords_per_world):
        v = joint_q[w * coords_per_world + i]
        if not wp.isfinite(v) or wp.abs(v) > EXPLODED:
            bad = 1
    for i in range(dofs_per_world):
        v = joint_qd[w * dofs_per_world + i]
        if not wp.isfinite(v) or wp.abs(v) > EXPLODED:
            bad = 1
    n = episode_length[w] + 1
    episode_length[w] = n
    p = base_pos[w]
    f = int(0)
    s = int(0)
    t = int(0)
    if bad == 0:
        if gravity_b[w][2] > fall_gravity_z:
            f = 1
        if body_contact_ends != 0:
            for k in range(2):  # the two body links
                if wp.length(contact_force[w * CONTACT_BODIES + k]) > 1.0:
                    f = 1
        if success_height > 0.0 and p[2] >= success_height:
            s = 1
        if n >= max_episode_length:
            t = 1
        max_height[w] = wp.max(max_height[w], p[2])
    fell[w] = f
    success[w] = s
    time_out[w] = t
    invalid[w] = bad
    d = bad != 0 or f != 0 or s != 0 or t != 0
    done[w] = wp.where(d, 1.0, 0.0)
    reset[w] = d
    reset_world_mask[w] = d


@wp.kernel
def finish_episodes(
    reset: wp.array[wp.bool],
    episode_sums: wp.array2d[float],
    num_terms: int,
    episode_length: wp.array[int],
    dt: float,
    success: wp.array[int],
    fell: wp.array[int],
    time_out: wp.array[int],
    invalid: wp.array[int],
    max_height: wp.array[float],
    spawn_height: wp.array[float],
    base_pos: wp.array[wp.vec3],
    level: wp.array[int],
    braced: wp.array[int],
    last_episode: wp.array2d[float],
    has_episode: wp.array[float],
):
    """Move a finishing world's episode into ``last_episode`` (reward terms per second, then EPISODE_STATS) and
    clear its sums. Logs average the last finished episode of every world that has one: no host sync needed. An
    episode from a braced start is not logged (its world keeps showing its last one from the floor)."""
    w = wp.tid()
    if not reset[w]:
        return
    seconds = wp.max(float(episode_length[w]) * dt, dt)
    for k in range(num_terms):
        if braced[w] == 0:
            last_episode[w, k] = episode_sums[w, k] / seconds
        episode_sums[w, k] = 0.0
    if braced[w] != 0:
        return
    p = base_pos[w]
    climbed = wp.max(max_height[w] - spawn_height[w], 0.0)
    c = num_terms  # EPISODE_STATS, in order
    last_episode[w, c + 0] = seconds
    last_episode[w, c + 1] = float(success[w])
    last_episode[w, c + 2] = float(fell[w])
    last_episode[w, c + 3] = float(time_out[w])
    last_episode[w, c + 4] = float(invalid[w])
    last_episode[w, c + 5] = max_height[w]
    last_episode[w, c + 6] = climbed / seconds
    last_episode[w, c + 7] = wp.sqrt(p[0] * p[0] + p[1] * p[1])
    last_episode[w, c + 8] = float(level[w])
    has_episode[w] = 1.0


@wp.kernel
def update_curriculum(
    reset: wp.array[wp.bool],
    mode: int,
    task_walk: int,
    success: wp.array[int],
    invalid: wp.array[int],
    max_height: wp.array[float],
    base_pos: wp.array[wp.vec3],
    command: wp.array2d[float],
    episode_length: wp.array[int],
    dt: float,
    promote_at: float,
    demote_below: float,
    global_step: wp.array[int],
    schedule_steps: int,
    num_levels: int,
    num_columns: int,
    seed: int,
    braced: wp.array[int],
    level: wp.array[int],
    cell: wp.array[int],
):
    """At a world's reset, choose its next level and cell (legged_gym's promotion at reset).

    Climb (adaptive): promoted after a success or after the waist reached ``promote_at`` metres, demoted when it never
    got above ``demote_below``. Walk: promoted after walking ``promote_at`` metres from the cell centre, demoted after
    covering less than ``demote_below`` times the commanded distance; an episode from a braced start keeps the
    level. The column is drawn at random."""
    w = wp.tid()
    if not reset[w]:
        return
    lv = level[w]
    if mode == 0 and invalid[w] == 0 and braced[w] == 0:
        if task_walk != 0:
            p = base_pos[w]
            walked = wp.sqrt(p[0] * p[0] + p[1] * p[1])
            asked = wp.sqrt(command[w, 0] * command[w, 0] + command[w, 1] * command[w, 1])
            asked = asked * float(episode_length[w]) * dt
            if walked >= promote_at:
                lv += 1
            elif walked < demote_below * asked:
                lv -= 1
        else:
            if success[w] != 0 or max_height[w] >= promote_at:
                lv += 1
            elif max_height[w] < demote_below:
                lv -= 1
    elif mode == 1:
        lv = int(float(global_step[0]) / float(schedule_steps) * float(num_levels))
    lv = wp.clamp(lv, 0, num_levels - 1)
    rng = wp.rand_init(seed, w + 7919 * global_step[0])
    col = int(wp.randi(rng)) % num_columns
    if col < 0:
        col += num_columns
    level[w] = lv
    cell[w] = lv * num_columns + col


@wp.kernel
def draw_starts(
    reset: wp.array[wp.bool],
    cell: wp.array[int],
    cell_origin: wp.array[wp.vec3],
    cell_can_brace: wp.array[int],
    share: float,
    height_lo: float,
    height_hi: float,
    seed: int,
    global_step: wp.array[int],
    braced: wp.array[int],
    start_z: wp.array[float],
):
    """A reset world's start: braced on the walls with probability ``share`` (where its cell allows), the waist
    drawn in [height_lo, height_hi] above the floor (a chimney cell's floor lies at z = 0; its origin is the spawn
    height above it, terrain.chimney_spawn); else standing on the floor at its cell's origin."""
    w = wp.tid()
    if not reset[w]:
        return
    rng = wp.rand_init(seed + 104729, w + 7919 * global_step[0])
    u = wp.randf(rng)
    h = wp.randf(rng, height_lo, height_hi)
    if u < share and cell_can_brace[cell[w]] != 0:
        braced[w] = 1
        start_z[w] = h
    else:
        braced[w] = 0
        start_z[w] = cell_origin[cell[w]][2]


@wp.kernel
def reset_state(
    reset: wp.array[wp.bool],
    cell: wp.array[int],
    cell_spawn_q: wp.array2d[float],
    braced: wp.array[int],
    cell_braced_q: wp.array2d[float],
    start_z: wp.array[float],
    coords_per_world: int,
    dofs_per_world: int,
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
):
    """Masked reset of Newton's state: the spawn pose of the world's cell (or its braced stance, the waist at
    ``start_z``), at rest."""
    w, i = wp.tid()
    if not reset[w]:
        return
    if i < coords_per_world:
        q = cell_spawn_q[cell[w], i]
        if braced[w] != 0:
            q = cell_braced_q[cell[w], i]
            if i == 2:
                q = start_z[w]
        joint_q[w * coords_per_world + i] = q
    if i < dofs_per_world:
        joint_qd[w * dofs_per_world + i] = 0.0


@wp.kernel
def place_cell_boxes(
    reset: wp.array[wp.bool],
    cell: wp.array[int],
    cell_box_xform: wp.array2d[wp.transform],
    cell_box_scale: wp.array2d[wp.vec3],
    box_shape: wp.array2d[int],
    shape_transform: wp.array[wp.transform],
    shape_scale: wp.array[wp.vec3],
):
    """Per-world box terrain: a reset world's boxes take the pose and size of its (new) cell's."""
    w, k = wp.tid()
    if not reset[w]:
        return
    shape_transform[box_shape[w, k]] = cell_box_xform[cell[w], k]
    shape_scale[box_shape[w, k]] = cell_box_scale[cell[w], k]


@wp.kernel
def reset_buffers(
    reset: wp.array[wp.bool],
    start_z: wp.array[float],
    num_actions: int,
    episode_length: wp.array[int],
    max_height: wp.array[float],
    spawn_height: wp.array[float],
    last_actions: wp.array2d[float],
    air_time: wp.array2d[float],
):
    w = wp.tid()
    if not reset[w]:
        return
    episode_length[w] = 0
    z = start_z[w]
    max_height[w] = z
    spawn_height[w] = z
    for j in range(num_actions):
        last_actions[w, j] = 0.0
    for k in range(4):
        air_time[w, k] = 0.0


@wp.kernel
def count_step(global_step: wp.array[int]):
    global_step[0] = global_step[0] + 1
