"""Weight assist (climb; not in the paper): a per-world curriculum on gravity, so that a robot that cannot yet hold
itself on three feet while the fourth swings learns the swing lighter, and carries its full weight as it gets better.

Every world carries ``scale`` times its gravity. At a world's reset its scale grows by ``step`` after an episode that
climbed (a success, or the waist ``climb_gain`` metres above its start) and shrinks by ``step`` after one that fell
or stalled (under ``stall_gain`` metres); it stays within [lightest, 1]. Episodes started braced on the walls move it
only with ``count_braced``. legged_gym's promotion at reset, applied to the weight instead of the terrain.
"""

from __future__ import annotations

import warp as wp


@wp.kernel
def update_weight(
    reset: wp.array[wp.bool],
    invalid: wp.array[int],
    success: wp.array[int],
    fell: wp.array[int],
    max_height: wp.array[float],
    spawn_height: wp.array[float],
    braced: wp.array[int],
    count_braced: int,
    climb_gain: float,
    stall_gain: float,
    step: float,
    lightest: float,
    gravity: float,
    scale: wp.array[float],
    model_gravity: wp.array[wp.vec3],
):
    """Next gravity scale of every world in ``reset``, written into the model's per-world gravity."""
    w = wp.tid()
    if not reset[w] or invalid[w] != 0:  # an exploded episode says nothing of the policy
        return
    if braced[w] != 0 and count_braced == 0:
        return
    s = scale[w]
    gain = max_height[w] - spawn_height[w]
    if success[w] != 0 or gain >= climb_gain:
        s += step
    elif fell[w] != 0 or gain < stall_gain:
        s -= step
    s = wp.clamp(s, lightest, 1.0)
    scale[w] = s
    model_gravity[w] = wp.vec3(0.0, 0.0, -gravity * s)


@wp.kernel
def carried_masses(
    body_mass: wp.array[float],
    scale: wp.array[float],
    bodies_per_world: int,
    out: wp.array[float],
):
    """The links' masses times their world's gravity scale: the weight the legs carry, in kilograms at 1 g (the
    critic's mass observation, so that its value estimate sees the assist)."""
    w, b = wp.tid()
    i = w * bodies_per_world + b
    out[i] = body_mass[i] * scale[w]
