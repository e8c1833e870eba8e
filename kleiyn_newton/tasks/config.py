"""Task configuration: one dataclass tree per task (``tasks/climb.py``, ``tasks/walk.py``), every number of an
environment in one place. ``train.py`` saves the resolved tree beside each run and can override any field."""

from __future__ import annotations

from dataclasses import dataclass, field

from kleiyn_newton import robot
from kleiyn_newton.terrain import BOX_ARC_SEGMENTS
from kleiyn_newton.world import SimConfig


@dataclass
class ControlConfig:
    """Actions are offsets from the default pose: target = default + action_scale * clip(action)."""

    action_scale: float = robot.ACTION_SCALE
    action_clip: float = 100.0  # legged_gym's bound on raw policy outputs
    # Joint torque: the PD law, then each motor's limit: its peak torque, falling linearly with speed to zero at the
    # no-load speed while it drives the joint (the torque-speed line); braking torque is limited by the peak only.
    torque_speed_limit: bool = True


@dataclass
class RandomizationConfig:
    """Domain randomisation (paper: foot friction 0.7-0.95, link masses and inertias, velocity pushes of 0-1 m/s
    on the front body, continuous random external force and torque on it). Friction, masses and inertias are drawn
    per world when the environment is built (legged_gym's scheme); pushes and wrenches during episodes."""

    enabled: bool = True
    foot_friction: tuple[float, float] = (0.7, 0.95)
    mass_scale: tuple[float, float] = (0.9, 1.1)  # CHOICE: +-10 % per link
    inertia_scale: tuple[float, float] = (0.9, 1.1)  # CHOICE: on top of the mass scale, per link
    push_interval_s: float = 8.0  # CHOICE: legged_gym's 15 s is long for 20 s episodes
    push_velocity: tuple[float, float] = (0.0, 1.0)  # [m/s], random direction
    external_force: float = 10.0  # CHOICE: [N] per axis, uniform in [-f, f]
    external_torque: float = 2.0  # CHOICE: [N m] per axis
    external_resample_s: float = 2.0  # a new random wrench this often (continuous, piecewise constant)


@dataclass
class NoiseConfig:
    """Uniform observation noise, per actor-observation block (legged_gym's scales); the critic gets none unless
    ``critic`` is set."""

    enabled: bool = True
    ang_vel: float = 0.2
    gravity: float = 0.05
    joint_pos: float = 0.01
    joint_vel: float = 1.5
    critic: float = 0.0  # uniform noise bound on every privileged value


@dataclass
class CurriculumConfig:
    """Terrain levels. ``adaptive``: at its reset a world is promoted after a success or after climbing (walking)
    far enough, demoted after failing low, and placed at a cell of its level in a random column. ``schedule``: every
    world's level follows a global linear schedule over ``schedule_steps`` control steps. ``fixed``: every world
    stays at ``start_level``. With a fixed-r terrain (``fixed_radius``, the paper's r ablation) every level has that
    junction radius and only the roughness rises with the level."""

    mode: str = "adaptive"
    start_level: int = 0
    promote_height: float = 2.0  # [m] climb: promoted when the episode's highest waist reached this (or success)
    demote_height: float = 0.8  # [m] climb: demoted when the episode never got higher than this
    schedule_steps: int = 48_000  # schedule mode: control steps (per world) to reach the last level


@dataclass
class EnvConfig:
    task: str = "climb"
    num_envs: int = 4096
    seed: int = 0
    waist: bool = True  # False: the locked-waist robot of the paper's ablation
    episode_length_s: float = 20.0
    terrain: str = "climb_grid"  # a committed terrain (climb_grid, climb_eval, walk_grid), "flat", or a USD path
    fixed_radius: float | None = None  # build a one-level chimney grid with this junction radius r (r ablation)
    wall_seeds: int = 1  # > 1: the climb grid with each width that many times, each with walls of its own roughness
    # The climb grid's chimney widths [m] (None: terrain.ClimbGridConfig's, the paper's 0.90-1.10 m); e.g. adding
    # 0.80 and 0.85 m trains narrower gaps than a rough 0.90 m wall's narrowest (docs/training.md).
    wall_widths: tuple[float, ...] | None = None
    # A chimney terrain's cells as per-world boxes (terrain.cell_boxes; MuJoCo's own collision) instead of its meshes:
    # each world holds its own cell, moved and resized when the world changes cell. terrain_box_tile > 0 [m] splits
    # the wall faces into tiles of about that size that carry the roughness (piecewise constant; the arcs stay
    # smooth); 0 leaves the roughness out. terrain_box_arc_segments: slabs per arc, on tangents of the ellipse (fewer:
    # fewer collision pairs and contacts, a coarser arc; at r = 0.3 m 4 slabs widen the gap by up to 11.2 mm, 6 by
    # 5.1 mm, 12 by 1.3 mm). The climbing task's defaults: tasks/climb.py.
    terrain_boxes: bool = False
    terrain_box_tile: float = 0.0
    terrain_box_arc_segments: int = BOX_ARC_SEGMENTS
    # Commands: name -> (low, high), resampled at reset and every ``command_resample_s``.
    commands: dict[str, tuple[float, float]] = field(default_factory=dict)
    command_resample_s: float = 10.0
    # legged_gym's heading command (walking; 0: off). The yaw-rate command is not drawn but steers towards a heading
    # drawn with the other commands, uniform in (-pi, pi): omega_z = heading_gain * wrap(heading - yaw) every step,
    # within omega_z's range. A drawn yaw rate instead turns the robot on circles of radius |v| / |omega_z|, which
    # rarely leave the cell (the walking curriculum promotes at half a cell) or reach the stairs' risers.
    heading_gain: float = 0.0
    rewards: dict[str, float] = field(default_factory=dict)  # term name -> weight
    reward_dt_scale: bool = True  # legged_gym: every weight is multiplied by the control period
    # legged_gym's only_positive_rewards (its default): each step's reward without the termination term is clipped at
    # zero, then that term is added. Without it an early policy's per-step penalties (about 0.3 a step) soon outweigh
    # the termination penalty (10), and ending the episode pays: a CPU probe run (64 worlds) had learned 0.4 s
    # episodes after 120 iterations (docs/training.md).
    only_positive_rewards: bool = True
    # A reward curriculum (off at 0): the penalties start at penalty_ramp_start of their weight and reach it after
    # penalty_ramp_steps control steps, so that early exploration's penalties do not clip every step's reward to
    # zero (CPU probes: docs/training.md). Termination and the positive terms keep their weights throughout.
    penalty_ramp_steps: int = 0
    penalty_ramp_start: float = 0.1
    # Gravity [m/s^2, downward] of every world. Below 9.81 the robot weighs less, so that fewer feet hold it on the
    # walls (a probe: docs/training.md, "lighter robot"). The paper's is 9.81; play.py takes the run's unless --set.
    gravity: float = 9.81
    control: ControlConfig = field(default_factory=ControlConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    sim: SimConfig = field(default_factory=SimConfig)

    @property
    def max_episode_length(self) -> int:
        return round(self.episode_length_s / self.sim.control_dt)
