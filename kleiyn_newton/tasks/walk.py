"""The locomotion task (paper, "Locomotion"): follow commanded (v_x, v_y, omega_z) over flat ground, rough ground
and ~150 mm stairs, with the same robot and setup as climbing."""

from __future__ import annotations

from dataclasses import dataclass, field

from kleiyn_newton.tasks.config import CurriculumConfig, EnvConfig

# legged_gym's locomotion terms and weights, in the order of the reward kernel's terms (WALK_TERMS).
WALK_REWARDS = {
    "tracking_lin_vel": 1.0,
    "tracking_ang_vel": 0.5,
    "lin_vel_z": -2.0,
    "ang_vel_xy": -0.05,
    "orientation": -1.0,
    "rated_torques": -1e-3,
    "dof_acc": -2.5e-7,
    "action_rate": -0.01,
    "collision": -1.0,
    "feet_air_time": 1.0,
    "stumble": 0.0,  # legged_gym's term, off as there: a fork can weigh it (docs/training.md, "Stairs up at 0.5 m/s")
    "dof_pos_limits": -10.0,
    "termination": -200.0,
}

# Walking levels (legged_gym's rule, env._curriculum): promoted after ending an episode this share of a cell from the
# cell's centre (half a cell: walked off it), demoted after covering under this share of the commanded distance.
PROMOTE_CELL_SHARE = 0.5
DEMOTE_COMMAND_SHARE = 0.5


@dataclass
class WalkConfig(EnvConfig):
    task: str = "walk"
    terrain: str = "walk_grid"
    commands: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {"v_x": (-1.0, 1.0), "v_y": (-0.5, 0.5), "omega_z": (-1.0, 1.0)}
    )
    rewards: dict[str, float] = field(default_factory=lambda: dict(WALK_REWARDS))
    # Walking levels: PROMOTE_CELL_SHARE and DEMOTE_COMMAND_SHARE (above), not the climbing heights.
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    fall_gravity_z: float = -0.5  # terminate when tilted beyond 60 degrees
    tracking_sigma: float = 0.25
    feet_air_time_target: float = 0.5  # [s]
    heading_gain: float = 0.5  # legged_gym's
    min_command: float = 0.2  # commands below this (norm of v_xy) are set to zero: standing still is a skill too
