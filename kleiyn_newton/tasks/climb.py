"""The chimney-climbing task (paper, "Reinforcement Learning via CGCL"): climb between two walls at a commanded
vertical speed v_z_ref in [0, 0.6] m/s, from standing on the floor (p_z = 0.4 m) to p_z >= 3 m."""

from __future__ import annotations

from dataclasses import dataclass, field

from kleiyn_newton.tasks.config import EnvConfig

# The paper's reward table, in the order of the reward kernel's terms (kernels/rewards.py: CLIMB_TERMS).
CLIMB_REWARDS = {
    "tracking_velocity": 3.0,
    "collision": -1.0,
    "climb_high": 5.0,
    "termination": -500.0,
    "orientation": -10.0,
    "rated_torques": -3e-2,
    "dof_acc": -1e-6,
    "dof_vel": -3e-4,
    "dof_pos_limits": -10.0,
    "dof_vel_limits": -0.1,
    "torque_limits": -1e-3,
    "center": -0.1,
    "yaw": -1.0,
    "collar_angles": -1.0,
    "low_foot": 0.05,
    "base_height": 0.4,
}


@dataclass
class WeightAssistConfig:
    """A curriculum on the robot's weight (not in the paper; off by default; kernels/assist.py): every world starts at
    ``start`` of gravity, one ``step`` heavier after an episode that climbed ``climb_gain`` [m] above its start (or
    succeeded), one lighter after one that fell or stayed within ``stall_gain`` [m] of it, within [lightest, 1].
    Evaluations (play.py) run without it, at ``gravity``. ``count_braced``: whether episodes that started braced on
    the walls move the weight too; False leaves it to the floor starts, which evaluations use (a world's braced
    episodes then carry the weight its floor episodes earned)."""

    enabled: bool = False
    start: float = 0.5
    lightest: float = 0.3
    step: float = 0.05
    climb_gain: float = 1.0
    stall_gain: float = 0.3
    count_braced: bool = True


@dataclass
class ClimbConfig(EnvConfig):
    task: str = "climb"
    terrain: str = "climb_grid"
    # The chimney as per-world boxes (MuJoCo's collision), terrain.BOX_ARC_SEGMENTS slabs per arc and the walls in 1 m
    # tiles that carry the roughness: on an H100 the env step ran at 351 k env-steps/s at 4096 worlds, the meshes
    # (Newton's pipeline) at 61 k (docs/terrain.md, docs/performance.md). The meshes stay the terrain that play.py
    # evaluates on.
    terrain_boxes: bool = True
    terrain_box_tile: float = 1.0
    commands: dict[str, tuple[float, float]] = field(default_factory=lambda: {"v_z": (0.0, 0.6)})
    rewards: dict[str, float] = field(default_factory=lambda: dict(CLIMB_REWARDS))
    success_height: float = 3.0  # [m] waist height that counts a success and resets
    # Braced starts (not in the paper; off at 0): this share of resets puts the robot on the vertical walls instead
    # of the floor, level, every foot touching its wall (robot.braced_leg_angles), the waist at a height drawn from
    # braced_start_height [m above the floor]. Those episodes neither move the curriculum nor enter the logged episode
    # statistics, so that both keep describing climbs from the floor. Cells too narrow for the straight torso keep
    # the floor start.
    braced_start_share: float = 0.0
    braced_start_height: tuple[float, float] = (1.3, 2.0)
    # The pose the actions are offsets from (not in the paper; 0: the standing pose, robot.DEFAULT_JOINT_POS): the
    # braced stance of a chimney this wide [m] (robot.braced_pose), so that a policy's zero output presses the
    # feet into any narrower walls, as a walking policy's zero output stands. With 1.1-1.2 m zero actions held 7 of 8
    # worlds on the first level's 0.9-1.1 m walls for 4 s (scripts/braced_hold.py --gap), but from the floor the
    # feet push out against the arcs and fold the torso at the waist, whose motor a trained probe held at its peak
    # torque (docs/training.md).
    default_brace_gap: float = 0.0
    fall_gravity_z: float = 0.2  # terminate when the gravity direction's z in the body frame exceeds this
    weight_assist: WeightAssistConfig = field(default_factory=WeightAssistConfig)
    tracking_sigma: float = 0.01  # f(x, sigma) of the tracking term
    base_height_target: float = 0.6  # [m] of the base-height term
    low_foot_height: float = 0.2  # [m] of the low-foot term
