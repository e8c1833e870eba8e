"""The rsl-rl environment for KLEIYN's tasks (``climb``, ``walk``): Newton worlds plus the task's Warp kernels, one
CUDA graph per control step, results handed to torch zero-copy.

One ``step()``: actions -> PD targets; ``substeps`` x (PD torques with motor limits, external wrench, collision,
SolverMuJoCo); contact forces; task state; terminations; rewards; episode logs; curriculum; masked resets (forward
kinematics and solver reset for the reset worlds only); commands and disturbances; observations. All of it runs on
the device; on CUDA it is captured once as a graph and replayed (``SimConfig.use_graph``; the CPU can replay graphs
too, or launch the same kernels one by one). torch sees every buffer through ``wp.to_torch`` views; what leaves
``step()`` is cloned, since rsl-rl keeps the observation it acted on (rsl_rl#222).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import torch
import warp as wp
from rsl_rl.env import VecEnv
from tensordict import TensorDict

import newton
from kleiyn_newton import paths, robot
from kleiyn_newton.assets.terrain import read_cell_table, write_terrain_usd
from kleiyn_newton.kernels import assist as ka
from kleiyn_newton.kernels import control as kc
from kleiyn_newton.kernels import episodes as ke
from kleiyn_newton.kernels import observations as ko
from kleiyn_newton.kernels import randomization as kr
from kleiyn_newton.kernels import rewards as kw
from kleiyn_newton.kernels import state as ks
from kleiyn_newton.tasks import EnvConfig, make_config
from kleiyn_newton.tasks.walk import DEMOTE_COMMAND_SHARE, PROMOTE_CELL_SHARE
from kleiyn_newton.terrain import (
    BOX_ARC_SEGMENTS, EVAL_WIDTH_RANGE, ChimneyCell, ClimbGridConfig, TerrainGrid, WalkGridConfig, box_poses,
    cell_boxes, chimney_grid,
)
from kleiyn_newton.world import RobotIndex, World

# -- observation layouts (sizes from the robot spec) ---------------------------------------------------------------

POLICY_BLOCKS = (("ang_vel", 3), ("gravity", 3), ("joint_pos", robot.NUM_JOINTS), ("joint_vel", robot.NUM_JOINTS))
CRITIC_BLOCKS = (
    ("wall_distance", 1),
    ("wall_normal", 3),
    ("joint_torque", robot.NUM_JOINTS),
    ("position", 3),
    ("orientation", 4),
    ("velocity", 3),
    ("ang_vel_world", 3),
    ("foot_friction", len(robot.LEGS)),
    ("link_mass", robot.NUM_LINKS),
    ("external_force", 3),
    ("external_torque", 3),
)


def layout(blocks) -> dict[str, slice]:
    """Block name -> slice of the observation vector."""
    out, at = {}, 0
    for name, size in blocks:
        out[name] = slice(at, at + size)
        at += size
    return out


def policy_layout(num_commands: int) -> dict[str, slice]:
    return layout((*POLICY_BLOCKS, ("commands", num_commands)))


CRITIC_LAYOUT = layout(CRITIC_BLOCKS)
CRITIC_DIM = sum(size for _, size in CRITIC_BLOCKS)  # 58
assert CRITIC_DIM == 58 and sum(size for _, size in POLICY_BLOCKS) == 32

TASK_TERMS = {"climb": kw.CLIMB_TERMS, "walk": kw.WALK_TERMS}
# Key of the per-step log that counts the worlds behind its episode means (the runner drops means of steps with
# none, which would otherwise read as zeros: e.g. the first 20 s after a resume, when every world starts anew).
EPISODES_LOGGED = "episodes_logged"
EPISODE_MEAN_PREFIXES = ("Episode_Reward/", "Episode/")  # per-term reward sums, then EPISODE_STATS
CACHE_DIR = Path(os.environ.get("KLEIYN_CACHE", Path.home() / ".cache" / "kleiyn-newton"))


def resolve_terrain(cfg: EnvConfig) -> Path | None:
    """The terrain USD of a config: a committed terrain by name, "flat", a path, or a chimney grid generated once
    into the cache: with a fixed junction radius r (``fixed_radius``), with ``wall_seeds`` columns per width, or with
    other widths (``wall_widths``)."""
    seeds = int(cfg.wall_seeds)
    if seeds < 1:
        raise ValueError(f"wall_seeds must be >= 1, got {seeds}")
    widths = None if cfg.wall_widths is None else tuple(float(w) for w in cfg.wall_widths)
    if widths is not None and (not widths or not all(EVAL_WIDTH_RANGE[0] <= w <= EVAL_WIDTH_RANGE[1] for w in widths)):
        raise ValueError(f"wall_widths {cfg.wall_widths}: one or more widths, each in [{EVAL_WIDTH_RANGE[0]}, "
                         f"{EVAL_WIDTH_RANGE[1]}] m")
    grown = seeds > 1 or widths is not None
    if grown and cfg.fixed_radius is None and cfg.terrain != "climb_grid":
        raise ValueError(f"wall_seeds and wall_widths shape the climb_grid; terrain {cfg.terrain!r} is none")
    if cfg.fixed_radius is not None or grown:
        grid, name = ClimbGridConfig(wall_seeds=seeds), "terrain_climb_grid"
        if widths is not None:
            grid = dataclasses.replace(grid, widths=widths)
            name += "_w" + "-".join(f"{w:.3f}" for w in widths)
        if cfg.fixed_radius is not None:
            r = float(cfg.fixed_radius)
            if not 0.0 <= r < 0.45:
                raise ValueError(f"fixed_radius {r} m outside [0, 0.45)")
            grid, name = dataclasses.replace(grid, radius_start=r, radius_end=r), f"{name}_r{r:.3f}"
        path = CACHE_DIR / (f"{name}_seeds{seeds}.usdc" if seeds > 1 else f"{name}.usdc")
        if not path.is_file():  # each process writes its own file, then renames it (torchrun's ranks race here)
            part = path.with_suffix(f".{os.getpid()}.usdc")
            write_terrain_usd(chimney_grid(grid), part)
            os.replace(part, path)
        return path
    if cfg.terrain == "flat":
        return None
    path = paths.TERRAINS.get(cfg.terrain, Path(cfg.terrain))
    if not path.is_file():
        raise FileNotFoundError(f"terrain {cfg.terrain!r}: no such committed terrain or file")
    return path


def cell_box_table(t: TerrainGrid, tile: float = 0.0, arc_segments: int = BOX_ARC_SEGMENTS) -> np.ndarray:
    """Every cell of a chimney terrain as boxes at its place in the grid (cells x boxes x 7, terrain.BOX_FIELDS). With
    ``tile`` > 0 [m] the wall faces are tiles about that size carrying the cells' roughness, the same tile count in
    every cell; 0: one smooth box per face. ``arc_segments`` slabs per arc."""
    if "radius" not in t.params:
        raise ValueError(f"terrain_boxes needs a chimney terrain (climb_grid, climb_eval), not {t.name!r}")
    if tile < 0:
        raise ValueError(f"terrain_box_tile must be >= 0 m, got {tile}")
    if arc_segments < 1:
        raise ValueError(f"terrain_box_arc_segments must be >= 1, got {arc_segments}")
    p, n = t.params, t.num_cells
    cells = [
        ChimneyCell(width=float(p["width"][c]), radius=float(p["radius"][c]), length=float(p["length"][c]),
                    roughness=float(p.get("roughness", np.zeros(n))[c]),
                    roughness_scale=float(p.get("roughness_scale", np.full(n, 0.3))[c]),
                    seed=int(p.get("seed", np.arange(n))[c]))
        for c in range(n)
    ]
    tiles = (1, 1)
    if tile > 0:
        face = cells[0].height - cells[0].arc_height  # the wall above the arc, the same in every cell
        tiles = (math.ceil(max(c.length for c in cells) / tile), math.ceil(face / tile))
    return np.stack([cell_boxes(cell, centre=t.origins[c, :2], segments=arc_segments, tiles=tiles)
                     for c, cell in enumerate(cells)])


def flat_table() -> TerrainGrid:
    return TerrainGrid(
        name="flat", num_levels=1, num_columns=1, origins=np.array([[0.0, 0.0, robot.STANDING_HEIGHT]]),
        level=np.zeros(1, dtype=int), column=np.zeros(1, dtype=int),
        params={"spawn_fold": np.zeros(1), "spawn_foot_x": np.full(1, robot.HIP_X)},
    )


class _Buffers:
    """Device arrays of the task, allocated once (graph capture needs fixed addresses)."""

    def __init__(self, n: int, num_actions: int, num_terms: int, num_policy: int, device):
        z = lambda *shape, dtype=float: wp.zeros(shape, dtype=dtype, device=device)  # noqa: E731
        s = ks.NUM_SLOTS
        self.actions = z(n, num_actions)  # raw policy output, written from torch
        self.clipped = z(n, num_actions)
        self.last_actions = z(n, num_actions)
        self.targets = z(n, num_actions)
        self.torque_joint = z(n, num_actions)  # control-period mean, model joint order
        self.wrench = z(n, dtype=wp.spatial_vector)
        self.base_pos = z(n, dtype=wp.vec3)
        self.base_vel = z(n, dtype=wp.vec3)
        self.base_quat = z(n, dtype=wp.quat)
        self.gravity_b = z(n, dtype=wp.vec3)
        self.ang_vel_b = z(n, dtype=wp.vec3)
        self.ang_vel_w = z(n, dtype=wp.vec3)
        self.lin_vel_b = z(n, dtype=wp.vec3)
        self.yaw = z(n)
        self.joint_pos = z(n, s)
        self.joint_vel = z(n, s)
        self.joint_acc = z(n, s)
        self.last_joint_vel = z(n, s)
        self.torque = z(n, s)
        self.foot_z = z(n, ks.NUM_FEET)
        self.wall_dist = z(n)
        self.wall_normal_b = z(n, dtype=wp.vec3)
        self.command = z(n, 3)
        self.heading = z(n)  # heading_gain > 0: the commanded heading [rad], which sets the yaw-rate command
        self.air_time = z(n, ks.NUM_FEET)
        self.landing_air_time = z(n, ks.NUM_FEET)
        self.first_contact = z(n, ks.NUM_FEET, dtype=int)
        self.episode_length = z(n, dtype=int)
        self.max_height = z(n)
        self.spawn_height = z(n)
        self.fell = z(n, dtype=int)
        self.success = z(n, dtype=int)
        self.time_out = z(n, dtype=int)
        self.invalid = z(n, dtype=int)
        self.done = z(n)
        self.reset = z(n, dtype=wp.bool)
        self.reset_world_mask = z(n + 1, dtype=wp.bool)  # SolverMuJoCo.reset: worlds + the global entry
        self.reward = z(n)
        self.raw = z(n, num_terms)
        self.weighted = z(n, num_terms)
        self.episode_sums = z(n, num_terms)
        self.last_episode = z(n, num_terms + len(ke.EPISODE_STATS))
        self.has_episode = z(n)
        self.level = z(n, dtype=int)
        self.cell = z(n, dtype=int)
        self.braced = z(n, dtype=int)  # this episode started braced on the walls (climb: braced_start_share)
        self.start_z = z(n)  # the waist's height at this episode's start
        self.foot_friction = z(n, ks.NUM_FEET)
        self.policy = z(n, num_policy)
        self.critic = z(n, CRITIC_DIM)
        self.global_step = z(1, dtype=int)


class KleiynEnv(VecEnv):
    """rsl-rl VecEnv for ``cfg.task`` ("climb" or "walk") with ``cfg.num_envs`` worlds on ``device``."""

    def __init__(self, cfg: EnvConfig | str, device: str | None = None):
        cfg = make_config(cfg) if isinstance(cfg, str) else cfg
        if cfg.task not in TASK_TERMS:
            raise ValueError(f"unknown task {cfg.task!r} (choose from: {', '.join(TASK_TERMS)})")
        if cfg.num_envs < 1:
            raise ValueError(f"num_envs must be a positive number of worlds, got {cfg.num_envs}")
        if not cfg.gravity > 0:
            raise ValueError(f"gravity must be a positive acceleration [m/s^2, downward], got {cfg.gravity}")
        self.cfg = cfg
        self.terms = TASK_TERMS[cfg.task]
        unknown = set(cfg.rewards) - set(self.terms)
        if unknown:
            raise ValueError(f"unknown reward terms for task {cfg.task!r}: {sorted(unknown)}")
        self.command_names = tuple(cfg.commands)
        n = self.num_envs = cfg.num_envs
        self.max_episode_length = cfg.max_episode_length
        self.step_dt = cfg.sim.control_dt
        self._walk = cfg.task == "walk"

        terrain = resolve_terrain(cfg)
        self.table = read_cell_table(terrain) if terrain is not None else flat_table()
        t = self.table
        if not np.array_equal(t.level * t.num_columns + t.column, np.arange(t.num_cells)):
            raise ValueError(f"terrain {t.name}: cells must be stored level-major")
        share = getattr(cfg, "braced_start_share", 0.0)  # the walking task has none
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"braced_start_share must be within 0..1, got {share}")
        lo, hi = getattr(cfg, "braced_start_height", (0.0, 0.0))
        self._braced_start = (float(share), float(lo), float(hi))  # draw_starts' share and height range
        assist = getattr(cfg, "weight_assist", None)  # the walking task has none
        self._assist = assist if assist is not None and assist.enabled else None
        if self._assist is not None and not 0.0 < assist.lightest <= assist.start <= 1.0:
            raise ValueError(f"weight_assist needs 0 < lightest <= start <= 1, got lightest {assist.lightest}, "
                             f"start {assist.start}")
        if share > 0:
            lowest = ChimneyCell().arc_height + robot.BRACE_DROP + robot.FOOT_RADIUS  # feet above the arcs
            if not lowest <= lo <= hi < cfg.success_height:
                raise ValueError(f"braced_start_height must be ordered within {lowest:.2f}..{cfg.success_height} m "
                                 f"(feet on the vertical walls, below success), got {cfg.braced_start_height}")
        level0 = min(max(cfg.curriculum.start_level, 0), t.num_levels - 1)
        # Every column equally often, in blocks of num_columns worlds: an evaluation's block of worlds per condition
        # meets each of its cells (e.g. wall seeds) alike. Any cell: the curriculum may send a world there later.
        cells = level0 * t.num_columns + np.arange(n) % t.num_columns
        if not cfg.waist and np.any(t.params["spawn_fold"] != 0):
            raise ValueError("the no-waist robot does not fit this terrain's narrowest chimneys (they need the waist)")
        self._cell_boxes = None  # (cells, boxes, 7)
        if cfg.terrain_boxes:
            self._cell_boxes = cell_box_table(t, cfg.terrain_box_tile, cfg.terrain_box_arc_segments)
        self.world = World(
            n, device, waist=cfg.waist, sim=cfg.sim, gravity=cfg.gravity,
            terrain=None if cfg.terrain_boxes else terrain, **t.spawn(cells),
            cell_boxes=None if self._cell_boxes is None else self._cell_boxes[cells], contact_forces=True,
            actuator_torques=False,  # the env drives the joints itself (_setup_actuators) and knows their torques
        )
        w = self.world
        self.index: RobotIndex = w.index
        self.device = str(w.device)  # rsl-rl (multi-GPU) wants "cuda:N" strings
        self.num_actions = self.index.num_joints
        self._torch_device = torch.device(self.device)
        if w.device.is_cuda:
            # One stream for torch and warp, so that the graph, the action copy and the views stay ordered. Not torch's
            # default stream: CUDA cannot capture a graph on the legacy default stream (NVIDIA/warp#1266).
            self._stream = torch.cuda.Stream(self._torch_device)
            torch.cuda.set_stream(self._stream)
            wp.set_stream(wp.stream_from_torch(self._stream), device=w.device, sync=True)  # after the world build

        with wp.ScopedDevice(w.device):
            self._setup_actuators()
            self._setup_constants()
            self.policy_layout = policy_layout(len(self.command_names))
            num_policy = self.policy_layout["commands"].stop
            self.buf = _Buffers(n, self.num_actions, len(self.terms), num_policy, w.device)
            wp.copy(self.buf.cell, wp.array(cells.astype(np.int32), dtype=int))
            wp.copy(self.buf.level, wp.array(np.full(n, level0, dtype=np.int32), dtype=int))
            self._setup_sensors()
            self._randomize_physics()
            self._setup_weight_assist()
        # The first episodes are drawn like every later one (braced starts included: an evaluation counts only each
        # world's first episode), and the solver starts from the reset state.
        self._restart_all()
        self._views()
        w.capture(self._step_graph, keep=[a for a in vars(self.buf).values() if isinstance(a, wp.array)])

    # -- setup ----------------------------------------------------------------------------------------------------
    def _setup_actuators(self):
        """The env drives the joints with its own PD law and motor limits (kernels/control.py) through joint_f: the
        MuJoCo position actuators imported from the USD drives are switched off."""
        m, idx = self.world.model, self.index
        ke, kd = m.joint_target_ke.numpy(), m.joint_target_kd.numpy()
        ke[:], kd[:] = 0.0, 0.0
        m.joint_target_ke.assign(ke)
        m.joint_target_kd.assign(kd)
        self.world.solver.notify_model_changed(newton.ModelFlags.JOINT_DOF_PROPERTIES)
        joints = [robot.SPEC.joint(name) for name in idx.joint_names]
        arr = lambda values: wp.array(np.asarray(values, dtype=np.float32), dtype=float)  # noqa: E731
        self.c_default = arr(self._default_pose(joints))
        self.c_lower, self.c_upper = arr([j.lower for j in joints]), arr([j.upper for j in joints])
        self.c_kp, self.c_kd = arr([j.kp for j in joints]), arr([j.kd for j in joints])
        self.c_peak = arr([j.motor.peak_torque for j in joints])
        self.c_no_load = arr([j.motor.no_load_speed for j in joints])

    def _default_pose(self, joints) -> list[float]:
        """The joint targets of zero actions: the standing pose, or with ``default_brace_gap`` the braced stance."""
        pose = {j.name: j.default for j in joints}
        gap = getattr(self.cfg, "default_brace_gap", 0.0)  # the walking task has none
        if gap:
            try:
                pose = robot.braced_pose(gap)
            except ValueError as e:
                raise ValueError(f"default_brace_gap {gap} m: {e}") from None
            for j in joints:
                if not j.lower <= pose[j.name] <= j.upper:
                    raise ValueError(f"default_brace_gap {gap} m puts {j.name} at {pose[j.name]:.3f} rad, outside its "
                                     f"range {j.lower}..{j.upper}")
        return [pose[j.name] for j in joints]

    def _setup_constants(self):
        cfg, t, idx = self.cfg, self.table, self.index
        arr = lambda values, dtype=float: wp.array(np.asarray(values), dtype=dtype)  # noqa: E731
        slots = [robot.SPEC.joint(name) for name in robot.JOINT_NAMES]
        mid = np.array([(j.lower + j.upper) / 2 for j in slots])
        half = np.array([(j.upper - j.lower) / 2 for j in slots])
        # Soft bands of the limit terms: 80 % of each joint's range about its middle (legged_gym's soft limits; the
        # paper's clip(theta, 0.8 min, 0.8 max) is this for ranges centred on zero, and for the knee ranges, which
        # exclude zero, would not bound the range at all), 60 % of the no-load speed, 80 % of the peak torque.
        self.c_pos_lo, self.c_pos_hi = arr(mid - 0.8 * half), arr(mid + 0.8 * half)
        speed = np.array([j.motor.no_load_speed for j in slots])
        peak = np.array([j.motor.peak_torque for j in slots])
        self.c_vel_lo, self.c_vel_hi = arr(-0.6 * speed), arr(0.6 * speed)
        self.c_tau_lo, self.c_tau_hi = arr(-0.8 * peak), arr(0.8 * peak)
        self.c_rated = arr([j.motor.rated_torque for j in slots])
        self.c_collars = arr([robot.JOINT_NAMES.index(f"{leg}_collar") for leg in robot.LEGS], int)
        self.c_slot_joint = arr(idx.spec_joint_dof, int)
        self.c_feet = arr(idx.foot_bodies, int)
        weights = np.array([cfg.rewards.get(name, 0.0) for name in self.terms])
        self.c_base_weights = arr(weights)  # as configured; c_weights: as applied (the penalty ramp scales them)
        self.c_weights = arr(weights)
        lo = [cfg.commands[c][0] for c in self.command_names] + [0.0] * (3 - len(self.command_names))
        hi = [cfg.commands[c][1] for c in self.command_names] + [0.0] * (3 - len(self.command_names))
        self.c_cmd_lo, self.c_cmd_hi = arr(lo), arr(hi)
        self.c_cell_origin = wp.array(t.origins.astype(np.float32), dtype=wp.vec3)
        walls = t.params.get("width", np.full(t.num_cells, -2.0)) / 2.0
        self.c_cell_wall_half = arr(walls)
        spawn = self.world.spawn_joint_q(**t.spawn(np.arange(t.num_cells)))
        self.c_cell_spawn_q = wp.array(spawn.astype(np.float32), dtype=float)
        braced, can_brace = self._braced_stances(spawn)
        self.c_cell_braced_q = wp.array(braced.astype(np.float32), dtype=float)
        self.c_cell_can_brace = wp.array(can_brace.astype(np.int32), dtype=int)
        self.c_body_com = self.world.model.body_com
        if self._cell_boxes is not None:
            self.c_cell_box_xform = wp.array(box_poses(self._cell_boxes).astype(np.float32), dtype=wp.transform)
            self.c_cell_box_scale = wp.array(self._cell_boxes[..., 4:].astype(np.float32), dtype=wp.vec3)
            box_shape = self.world.first_shape[:, None] + np.asarray(self.world.cell_box_shapes)[None, :]
            self.c_box_shape = wp.array(box_shape, dtype=int)
        dt = cfg.sim.control_dt
        self._dt_scale = dt if cfg.reward_dt_scale else 1.0
        steps = lambda seconds: max(1, round(seconds / dt))  # noqa: E731
        rz = cfg.randomization
        self._push_every = steps(rz.push_interval_s) if rz.enabled else 0
        self._wrench_every = steps(rz.external_resample_s) if rz.enabled else 0
        self._command_every = steps(cfg.command_resample_s)

    def _setup_sensors(self):
        """Contact forces on the paper's penalised links P and the feet, per world (SensorContact rows w * 10 + k)."""
        idx = self.index
        per_world = idx.contact_penalized_bodies + idx.foot_bodies
        bodies = [w * idx.bodies_per_world + b for w in range(self.num_envs) for b in per_world]
        self.sensor = newton.sensors.SensorContact(
            self.world.model, sensing_bodies=bodies, request_contact_attributes=False
        )

    def _randomize_physics(self):
        """Per-world foot friction, link masses and inertias (legged_gym draws these once, at creation)."""
        cfg, m, idx = self.cfg, self.world.model, self.index
        n, bpw = self.num_envs, idx.bodies_per_world
        foot_shape = self.world.first_shape[:, None] + np.asarray(idx.foot_shapes)[None, :]
        self._foot_shape = wp.array(foot_shape.astype(np.int32), dtype=int)
        rz = cfg.randomization
        if rz.enabled:
            mass0 = wp.array(m.body_mass.numpy()[:bpw], dtype=float)
            inertia0 = wp.array(m.body_inertia.numpy()[:bpw], dtype=wp.mat33)
            wp.launch(kr.randomize_links, dim=(n, bpw), inputs=[
                cfg.seed, bpw, mass0, inertia0, wp.vec2(*rz.mass_scale), wp.vec2(*rz.inertia_scale),
                m.body_mass, m.body_inv_mass, m.body_inertia, m.body_inv_inertia])
            wp.launch(kr.randomize_feet, dim=(n, 4), inputs=[
                cfg.seed, self._foot_shape, wp.vec2(*rz.foot_friction), m.shape_material_mu, self.buf.foot_friction])
            self.world.solver.notify_model_changed(
                newton.ModelFlags.BODY_INERTIAL_PROPERTIES | newton.ModelFlags.SHAPE_PROPERTIES
            )
        else:
            mu = m.shape_material_mu.numpy()[foot_shape]
            self.buf.foot_friction.assign(mu.astype(np.float32))

    def _setup_weight_assist(self):
        """Every world at ``weight_assist.start`` of gravity (kernels/assist.py); the critic then observes the
        links' carried masses instead of their masses. Without the assist both are the model's."""
        m = self.world.model
        self.weight_scale = wp.ones(self.num_envs, dtype=float)
        self.critic_mass = m.body_mass
        if self._assist is not None:
            self.critic_mass = wp.empty_like(m.body_mass)
            self._set_weight_scale(np.full(self.num_envs, self._assist.start))

    def _set_weight_scale(self, scale: np.ndarray):
        """Outside the step: every world's gravity scale and its gravity."""
        self.weight_scale.assign(scale.astype(np.float32))
        self.world.model.set_gravity(np.outer(scale, (0.0, 0.0, -self.cfg.gravity)))  # the local worlds'
        self._publish_weight()

    def _weight_assist(self):
        """Next gravity scale of the worlds in ``buf.reset`` (before their reset clears the episode's outcome)."""
        a, b = self._assist, self.buf
        wp.launch(ka.update_weight, dim=self.num_envs, inputs=[
            b.reset, b.invalid, b.success, b.fell, b.max_height, b.spawn_height, b.braced, int(a.count_braced),
            a.climb_gain, a.stall_gain, a.step, a.lightest, self.cfg.gravity, self.weight_scale,
            self.world.model.gravity])
        self._publish_weight()

    def _publish_weight(self):
        """The model's per-world gravity into MuJoCo, and the carried masses into the critic's buffer."""
        m, bpw = self.world.model, self.index.bodies_per_world
        self.world.solver.notify_model_changed(newton.ModelFlags.MODEL_PROPERTIES)
        wp.launch(ka.carried_masses, dim=(self.num_envs, bpw), inputs=[
            m.body_mass, self.weight_scale, bpw, self.critic_mass])

    # -- the step ---------------------------------------------------------------------------------------------------
    def _substep(self):
        w, b, idx = self.world, self.buf, self.index
        wp.launch(kc.pd_torques, dim=(self.num_envs, self.num_actions), inputs=[
            w.state_0.joint_q, w.state_0.joint_qd, b.targets, self.c_kp, self.c_kd, self.c_peak, self.c_no_load,
            int(self.cfg.control.torque_speed_limit), idx.coords_per_world, idx.dofs_per_world,
            1.0 / w.sim.substeps, w.control.joint_f, b.torque_joint])
        wp.launch(kc.apply_body_wrench, dim=self.num_envs, inputs=[
            b.wrench, idx.body("front_body"), idx.bodies_per_world, w.state_0.body_f])

    def _robot_state(self, update_acc: int):
        w, b, idx = self.world, self.buf, self.index
        wp.launch(ks.robot_state, dim=self.num_envs, inputs=[
            w.state_0.body_q, w.state_0.body_qd, self.c_body_com, w.state_0.joint_q, w.state_0.joint_qd,
            b.torque_joint, idx.bodies_per_world, idx.coords_per_world, idx.dofs_per_world, idx.body("front_body"),
            idx.body("back_body"), self.c_feet, self.c_slot_joint, b.cell, self.c_cell_origin, self.c_cell_wall_half,
            self.step_dt, update_acc,
            b.base_pos, b.base_vel, b.base_quat, b.gravity_b, b.ang_vel_b, b.ang_vel_w, b.lin_vel_b, b.yaw,
            b.joint_pos, b.joint_vel, b.joint_acc, b.last_joint_vel, b.torque, b.foot_z, b.wall_dist,
            b.wall_normal_b])

    def _sample_commands_and_wrench(self):
        cfg, b, n = self.cfg, self.buf, self.num_envs
        wp.launch(kr.sample_commands, dim=n, inputs=[
            cfg.seed, b.global_step, b.episode_length, self._command_every, self.c_cmd_lo, self.c_cmd_hi,
            len(self.command_names), getattr(cfg, "min_command", 0.0), int(cfg.heading_gain > 0.0), b.command,
            b.heading])
        rz = cfg.randomization
        wp.launch(kr.sample_wrench, dim=n, inputs=[
            cfg.seed, b.global_step, b.episode_length, self._wrench_every, rz.external_force, rz.external_torque,
            b.wrench])

    def _observations(self):
        cfg, b, nz = self.cfg, self.buf, self.cfg.noise
        on = 1.0 if nz.enabled else 0.0
        wp.launch(ko.observations, dim=self.num_envs, inputs=[
            b.ang_vel_b, b.gravity_b, b.joint_pos, b.joint_vel, b.command, len(self.command_names), b.wall_dist,
            b.wall_normal_b, b.torque, b.base_pos, b.base_quat, b.base_vel, b.ang_vel_w, b.foot_friction,
            self.critic_mass, self.index.bodies_per_world, b.wrench, on * nz.ang_vel, on * nz.gravity,
            on * nz.joint_pos, on * nz.joint_vel, on * nz.critic, cfg.seed, b.global_step, b.policy, b.critic])

    def _steer_to_heading(self):
        if self.cfg.heading_gain > 0.0:  # after the yaw is read, before the observations carry the command
            wp.launch(kr.steer_to_heading, dim=self.num_envs, inputs=[
                self.buf.heading, self.buf.yaw, self.cfg.heading_gain, self.c_cmd_lo, self.c_cmd_hi,
                self.buf.command])

    def _first_observation(self):
        self._sample_commands_and_wrench()
        self._robot_state(0)
        self._steer_to_heading()
        self._observations()

    def _braced_stances(self, spawn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per cell, the braced stance of braced starts (waist height set at reset) and whether the cell allows one:
        a chimney whose straight torso fits (no spawn fold) and whose walls the legs reach."""
        t = self.table
        q, ok = spawn.copy(), np.zeros(t.num_cells, dtype=bool)
        if "width" not in t.params:
            return q, ok
        for c in range(t.num_cells):
            try:
                q[c] = self.world.braced_joint_q(t.origins[c : c + 1], t.params["width"][c : c + 1])[0]
            except ValueError:  # walls out of the legs' reach
                continue
            ok[c] = t.params["spawn_fold"][c] == 0
        return q, ok

    def _step_graph(self):
        """Everything of one control step, on the device (captured as one graph)."""
        cfg, w, b, idx, n = self.cfg, self.world, self.buf, self.index, self.num_envs
        ctl = cfg.control
        wp.launch(kc.actions_to_targets, dim=(n, self.num_actions), inputs=[
            b.actions, self.c_default, self.c_lower, self.c_upper, ctl.action_scale, ctl.action_clip,
            b.clipped, b.targets])
        b.torque_joint.zero_()
        rz = cfg.randomization
        wp.launch(kr.push_robots, dim=n, inputs=[
            cfg.seed, b.global_step, b.episode_length, self._push_every, wp.vec2(*rz.push_velocity),
            idx.dofs_per_world, w.state_0.joint_qd])
        w.simulate(self._substep)
        self.sensor.update(w.state_0, w.contacts, observables=w.observables)
        contact_force = self.sensor.total_force
        self._robot_state(1)
        if self._walk:
            wp.launch(kw.feet_air_time, dim=(n, ks.NUM_FEET), inputs=[
                contact_force, self.step_dt, b.air_time, b.landing_air_time, b.first_contact])
        wp.launch(ke.terminations, dim=n, inputs=[
            w.state_0.joint_q, w.state_0.joint_qd, idx.coords_per_world, idx.dofs_per_world, b.base_pos,
            b.gravity_b, contact_force, self.max_episode_length, getattr(cfg, "success_height", 0.0),
            cfg.fall_gravity_z, int(self._walk), b.episode_length, b.max_height, b.fell, b.success, b.time_out,
            b.invalid, b.done, b.reset, b.reset_world_mask])
        self._rewards(contact_force)
        wp.launch(ke.finish_episodes, dim=n, inputs=[
            b.reset, b.episode_sums, len(self.terms), b.episode_length, self.step_dt, b.success, b.fell,
            b.time_out, b.invalid, b.max_height, b.spawn_height, b.base_pos, b.level, b.braced, b.last_episode,
            b.has_episode])
        self._curriculum()
        if self._assist is not None:
            self._weight_assist()
        wp.copy(b.last_actions, b.clipped)
        self._reset_masked()
        self._sample_commands_and_wrench()
        self._robot_state(0)
        self._steer_to_heading()
        self._observations()
        wp.launch(ke.count_step, dim=1, inputs=[b.global_step])

    def _curriculum(self):
        """Next level and cell of every world in ``buf.reset``."""
        cfg, b, cur = self.cfg, self.buf, self.cfg.curriculum
        if self._walk:  # walked off half a cell / covered under half the commanded way
            size = self.table.params.get("cell_size", np.array([WalkGridConfig().cell_size]))
            promote, demote = float(size[0]) * PROMOTE_CELL_SHARE, DEMOTE_COMMAND_SHARE
        else:
            promote, demote = cur.promote_height, cur.demote_height
        wp.launch(ke.update_curriculum, dim=self.num_envs, inputs=[
            b.reset, ke.CURRICULUM_MODES[cur.mode], int(self._walk), b.success, b.invalid, b.max_height,
            b.base_pos, b.command, b.episode_length, self.step_dt, promote, demote, b.global_step,
            max(1, cur.schedule_steps), self.table.num_levels, self.table.num_columns, cfg.seed, b.braced, b.level,
            b.cell])

    def _reset_masked(self):
        """Reset the worlds in ``buf.reset`` (and only those) to their cell's spawn pose, keeping the solver
        consistent: forward kinematics and SolverMuJoCo's per-world buffers for the same mask."""
        cfg, w, b, idx, n = self.cfg, self.world, self.buf, self.index, self.num_envs
        wp.launch(ke.draw_starts, dim=n, inputs=[
            b.reset, b.cell, self.c_cell_origin, self.c_cell_can_brace, *self._braced_start, cfg.seed,
            b.global_step, b.braced, b.start_z])
        wp.launch(ke.reset_state, dim=(n, max(idx.coords_per_world, idx.dofs_per_world)), inputs=[
            b.reset, b.cell, self.c_cell_spawn_q, b.braced, self.c_cell_braced_q, b.start_z, idx.coords_per_world,
            idx.dofs_per_world, w.state_0.joint_q, w.state_0.joint_qd])
        wp.launch(ke.reset_buffers, dim=n, inputs=[
            b.reset, b.start_z, self.num_actions, b.episode_length, b.max_height, b.spawn_height, b.last_actions,
            b.air_time])
        newton.eval_fk(w.model, w.state_0.joint_q, w.state_0.joint_qd, w.state_0, mask=b.reset)
        w.solver.reset(w.state_0, world_mask=b.reset_world_mask, flags=newton.StateFlags.NONE)
        if self._cell_boxes is not None:  # the new cell's walls; MuJoCo's geoms follow (a kernel over all of them)
            wp.launch(ke.place_cell_boxes, dim=self.c_box_shape.shape, inputs=[
                b.reset, b.cell, self.c_cell_box_xform, self.c_cell_box_scale, self.c_box_shape,
                w.model.shape_transform, w.model.shape_scale])
            w.solver.notify_model_changed(newton.ModelFlags.SHAPE_PROPERTIES)

    def _rewards(self, contact_force):
        cfg, b, n = self.cfg, self.buf, self.num_envs
        out = [b.raw, b.weighted, b.episode_sums, b.reward]
        term = self.terms.index("termination") if "termination" in self.terms else -1
        if cfg.penalty_ramp_steps > 0:
            wp.launch(kw.ramp_penalties, dim=len(self.terms), inputs=[
                self.c_base_weights, term, b.global_step, cfg.penalty_ramp_start, cfg.penalty_ramp_steps,
                self.c_weights])
        if self._walk:
            wp.launch(kw.walk_rewards, dim=n, inputs=[
                b.lin_vel_b, b.ang_vel_b, b.gravity_b, b.joint_pos, b.joint_acc, b.torque, b.clipped,
                b.last_actions, self.num_actions, contact_force, b.landing_air_time, b.first_contact, b.command,
                b.fell, b.invalid, self.c_pos_lo, self.c_pos_hi, self.c_rated, self.c_weights, self._dt_scale,
                cfg.tracking_sigma, cfg.feet_air_time_target, *out])
        else:
            wp.launch(kw.climb_rewards, dim=n, inputs=[
                b.base_pos, b.base_vel, b.gravity_b, b.yaw, b.joint_pos, b.joint_vel, b.joint_acc, b.torque,
                b.foot_z, contact_force, b.command, b.fell, b.invalid, self.c_pos_lo, self.c_pos_hi, self.c_vel_lo,
                self.c_vel_hi, self.c_tau_lo, self.c_tau_hi, self.c_rated, self.c_collars, self.c_weights,
                self._dt_scale, cfg.tracking_sigma, cfg.success_height, cfg.low_foot_height,
                cfg.base_height_target, *out])
        if cfg.only_positive_rewards:
            wp.launch(kw.clip_to_positive, dim=n, inputs=[b.weighted, term, b.reward])

    # -- torch side -------------------------------------------------------------------------------------------------
    def _views(self):
        t = lambda a: wp.to_torch(a)  # noqa: E731  (zero-copy)
        b = self.buf
        self._t_actions = t(b.actions)
        self._t_policy, self._t_critic = t(b.policy), t(b.critic)
        self._t_reward, self._t_done, self._t_time_out = t(b.reward), t(b.done), t(b.time_out)
        self._t_episode_length = t(b.episode_length)
        self._t_last_episode, self._t_has_episode = t(b.last_episode), t(b.has_episode)
        self._t_level, self._t_invalid = t(b.level), t(b.invalid)
        # Named terrain types (the walking grid's flat, rough, stairs): each one's mean level, to see which lags.
        self._t_cell = t(b.cell) if self.table.column_names else None
        self._t_weight_scale = t(self.weight_scale)
        # The penalty ramp's factor, read off a penalty's applied weight (the kernel is the one place it is computed).
        ramped = [k for k, name in enumerate(self.terms) if name != "termination" and self.cfg.rewards.get(name, 0) < 0]
        self._ramp_term = ramped[0] if self.cfg.penalty_ramp_steps > 0 and ramped else None
        self._t_weights, self._t_base_weights = t(self.c_weights), t(self.c_base_weights)
        self._invalid_total = torch.zeros((), device=self._torch_device)
        # Newton's pipeline drops contacts past its buffer without a word (SimConfig budgets): the count it found
        # over the capacity says so (above 1: contacts were lost this step).
        contacts = self.world.contacts if self.world.collision_pipeline is not None else None
        self._t_contact_count = None if contacts is None else wp.to_torch(contacts.rigid_contact_count)
        self._contact_capacity = None if contacts is None else float(max(contacts.rigid_contact_max, 1))
        rewards, stats = EPISODE_MEAN_PREFIXES
        self._log_names = [rewards + name for name in self.terms] + [stats + name for name in ke.EPISODE_STATS]

    @property
    def unwrapped(self):
        return self

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps into each world's episode (a view of the device counter the kernels use)."""
        return self._t_episode_length

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor):
        # rsl-rl assigns a new tensor (init_at_random_ep_len): copy it in, the graph keeps reading the same memory.
        self._t_episode_length.copy_(value.to(self._t_episode_length.dtype))

    def get_observations(self) -> TensorDict:
        return TensorDict(
            {"policy": self._t_policy.clone(), "critic": self._t_critic.clone()},
            batch_size=[self.num_envs], device=self._torch_device,
        )

    def step(self, actions: torch.Tensor):
        self._t_actions.copy_(actions)
        self.world.step()
        self._invalid_total += self._t_invalid.sum()
        extras = {"time_outs": self._t_time_out > 0, "log": self._log()}
        return self.get_observations(), self._t_reward.clone(), self._t_done.clone(), extras

    def _log(self) -> dict[str, torch.Tensor]:
        """Means over the last finished episode of every world that has finished one (device tensors; rsl-rl turns
        them into numbers once per iteration), and under EPISODES_LOGGED how many worlds that is."""
        has = self._t_has_episode
        count = has.sum()  # 0 until a world finishes an episode: the means below are then no data
        means = (self._t_last_episode * has[:, None]).sum(0) / count.clamp(min=1.0)
        log = dict(zip(self._log_names, means.unbind()))
        log[EPISODES_LOGGED] = count
        log["Curriculum/level"] = self._t_level.float().mean()
        if self._t_cell is not None:
            column = self._t_cell % self.table.num_columns
            for c, name in enumerate(self.table.column_names):
                here = column == c
                log[f"Curriculum/level_{name}"] = (self._t_level * here).sum() / here.sum().clamp(min=1)
        if self._assist is not None:
            log["Curriculum/weight"] = self._t_weight_scale.mean()
            log["Curriculum/full_weight_share"] = (self._t_weight_scale >= 1.0).float().mean()
        if self._ramp_term is not None:  # the factor applied at this step
            k = self._ramp_term
            log["Curriculum/penalty_scale"] = self._t_weights[k] / self._t_base_weights[k]
        log["Metrics/invalid_resets_total"] = self._invalid_total.clone()
        if self._t_contact_count is not None:
            log["Metrics/contact_buffer_use"] = self._t_contact_count[0].float() / self._contact_capacity
        return log

    # -- what a resumed run keeps ----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The environment's part of a checkpoint: the step counter (the curriculum schedule and the penalty ramp
        follow it) and every world's curriculum level (and weight-assist scale), so that a run trained in chunks goes
        on where it stopped."""
        state = {"global_step": int(self.buf.global_step.numpy()[0]),
                 "level": torch.from_numpy(self.buf.level.numpy().copy())}
        if self._assist is not None:
            state["weight_scale"] = torch.from_numpy(self.weight_scale.numpy().copy())
        return state

    def load_state_dict(self, state: dict) -> bool:
        """Continue from ``state_dict()``. The step counter always; the levels (and weight-assist scales, where
        saved) only for the same number of worlds (returns whether they were restored): every world then starts a
        new episode at a cell of its saved level, in its current column."""
        b = self.buf
        b.global_step.assign(np.array([int(state["global_step"])], dtype=np.int32))
        level = np.asarray(state["level"], dtype=np.int32)
        if level.shape != (self.num_envs,):
            return False
        scale = state.get("weight_scale")
        if self._assist is not None and scale is not None:
            with wp.ScopedDevice(self.world.device):
                self._set_weight_scale(np.clip(np.asarray(scale, dtype=np.float64), self._assist.lightest, 1.0))
        level = np.clip(level, 0, self.table.num_levels - 1)
        columns = self.table.column[b.cell.numpy()]
        with wp.ScopedDevice(self.world.device):
            b.level.assign(level)
            b.cell.assign((level * self.table.num_columns + columns).astype(np.int32))
        self._restart_all()
        return True

    def _restart_all(self):
        """Every world starts a new episode at its current ``buf.cell`` (outside the step, e.g. after a resume)."""
        b = self.buf
        with wp.ScopedDevice(self.world.device):
            b.reset.fill_(True)
            b.reset_world_mask.assign(np.arange(self.num_envs + 1) < self.num_envs)  # the last entry: world -1
            self._reset_masked()
            self._first_observation()
            b.reset.zero_()
            b.reset_world_mask.zero_()

    # -- convenience ------------------------------------------------------------------------------------------------
    def term_view(self, name: str) -> torch.Tensor:
        """Raw per-world values of a reward term at the last step (before weighting)."""
        return wp.to_torch(self.buf.raw)[:, self.terms.index(name)]
