"""Newton worlds of KLEIYN: load the USD once, replicate it into N worlds, build SolverMuJoCo, step on one device.

``World(num_worlds, device)`` is the physics layer under the environments: it owns the model, the solver, the two
states and the control, steps one control period (``substeps`` physics steps) with a CUDA graph where available,
and exposes :class:`RobotIndex`, the named index maps into Newton's flat per-world arrays, so that kernels never
hard-code an index.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import warp as wp

import newton
from newton.solvers import SolverMuJoCo

from kleiyn_newton import robot as spec_mod
from kleiyn_newton.assets.robot import ROBOT_PRIM, WAIST_VARIANT_SET
from kleiyn_newton.assets.terrain import TERRAIN_FRICTION, read_cell_table
from kleiyn_newton.paths import ROBOT_USD
from kleiyn_newton.robot import SPEC, STANDING_HEIGHT, RobotSpec
from kleiyn_newton.terrain import box_poses


def resolve_device(device: str | None = None) -> wp.context.Device:
    """``None`` means CUDA when a CUDA device is present, else the CPU. Raises ValueError on an unknown name."""
    if device is None:
        device = "cuda:0" if wp.is_cuda_available() else "cpu"
    try:
        return wp.get_device(device)
    except Exception as exc:  # Warp raises a bare RuntimeError for unknown or absent devices
        known = ", ".join(str(d) for d in wp.get_devices())
        raise ValueError(f"unknown device {device!r} (available: {known})") from exc


@dataclass
class SimConfig:
    """Physics settings of one control step."""

    substeps: int = spec_mod.SIM_SUBSTEPS
    control_dt: float = spec_mod.CONTROL_DT
    # MuJoCo's own collision (True) or Newton's CollisionPipeline (False, needed for concave terrain meshes);
    # None: MuJoCo's unless the scene has meshes.
    use_mujoco_contacts: bool | None = None
    solver: str = "newton"
    # Elliptic friction cones with a high impratio: with MuJoCo's default (pyramidal, impratio 1) soft friction
    # lets loaded feet creep, and the standing robot's feet slid 10 cm apart in 10 s; bracing between walls rests
    # entirely on friction holding.
    cone: str = "elliptic"
    impratio: float = 100.0
    integrator: str = "implicitfast"
    # The solver's iteration cap, mjlab's. A batched solve runs until its slowest world converges: climbing robots
    # average 1.8 iterations but the slowest of 4096 needs 15-17, and capping at 10 ran the climbing step 28 % faster
    # on an H100 (docs/performance.md). At 10 the bracing test still holds, and the GPU chunk-2 policy behaved on the
    # first curriculum level as at 20 (play.py --set env.sim.iterations=10: docs/training.md).
    iterations: int = 10
    ls_iterations: int = 20
    nconmax: int | None = 256  # contacts per world (a robot lying crumpled on a rough mesh wall: ~160)
    njmax: int | None = 256  # constraint rows per world
    use_graph: bool = True  # capture the control step as a graph (CUDA with a mempool, or the CPU)
    broad_phase: str | None = None  # Newton's pipeline only: "explicit" (its default), "sap" or "nxn"
    # Each shape's contact gap; two shapes count as in contact once closer than the sum of theirs (robot shape +
    # terrain), 1 cm here: at 5 ms substeps a foot moving 2 m/s advances 1 cm. Newton's default, 0.1 m, turned every
    # link near a wall or floor into contacts. MuJoCo's own collision uses the gap too: it finds and stores the pairs
    # within it, though only touching ones enter its solver (a robot standing on flat ground: 16 contacts with 0.1 m,
    # 4 with 5 mm, 12 solver rows either way). On the CGCL grid, Newton's pipeline made 122 triangle queries per world
    # with 2 cm against 50 with 5 mm (16 solver rows both), and on the H100 those queries were most of the climbing
    # step. Counts from `python -m kleiyn_newton.bench [--scenario env --task climb] --device cpu --sim contact_gap=G`.
    contact_gap: float = 0.005
    # Newton's pipeline only: buffer sizes per world (times the world count); None lets Newton estimate them. For
    # the CGCL grid at 4096 worlds its estimate is 4.1 M contacts and 186 M triangle pairs (13.6 GB), and the
    # narrow phase runs over the whole buffer every substep. MuJoCo takes at most nconmax contacts per world anyway.
    # Contacts past these budgets are dropped without a warning (the pipeline's check is off: verify_buffers=False).
    # Throwaway CPU rollouts with random actions (16 worlds) on levels 0 and 9 made 12-30 contacts per world with 2048
    # triangle pairs, within the run-to-run spread of the same rollouts with 100,000.
    rigid_contact_max_per_world: int | None = 256
    max_triangle_pairs_per_world: int | None = 2048

    @property
    def dt(self) -> float:
        return self.control_dt / self.substeps


def open_robot_stage(waist: bool = True, path: Path = ROBOT_USD):
    """Open the robot USD with the waist variant selected in the session layer (the file itself is untouched)."""
    from pxr import Usd  # noqa: PLC0415  (usd-core is heavy; import where used)

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"robot USD not found: {path} (generate it with `python -m kleiyn_newton.assets`)")
    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetSessionLayer())
    stage.GetPrimAtPath(ROBOT_PRIM).GetVariantSet(WAIST_VARIANT_SET).SetVariantSelection(
        "active" if waist else "locked"
    )
    return stage


def robot_builder(
    waist: bool = True, path: Path = ROBOT_USD, spec: RobotSpec = SPEC, gravity: float = 9.81
) -> newton.ModelBuilder:
    """One KLEIYN from its USD, standing in its default pose with the waist at ``STANDING_HEIGHT``. ``gravity``
    [m/s^2, downward] becomes the gravity of every world replicated from this builder."""
    builder = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, -gravity))
    SolverMuJoCo.register_custom_attributes(builder)
    builder.add_usd(open_robot_stage(waist, path), enable_self_collisions=False)
    labels = [lbl.rsplit("/", 1)[-1] for lbl in builder.body_label]
    if labels != list(spec.link_names):
        raise ValueError(f"robot USD {path} does not match the spec: links {labels} != {list(spec.link_names)}")
    # Default pose: root (front body frame = waist) at standing height, level; joints at their default angles.
    q_start = builder.joint_q_start
    for j, lbl in enumerate(builder.joint_label):
        name = lbl.rsplit("/", 1)[-1]
        if builder.joint_type[j] == newton.JointType.FREE:
            builder.joint_q[q_start[j] : q_start[j] + 7] = [0.0, 0.0, STANDING_HEIGHT, 0.0, 0.0, 0.0, 1.0]
        elif builder.joint_type[j] == newton.JointType.REVOLUTE:
            builder.joint_q[q_start[j]] = spec.joint(name).default
    return builder


@dataclass(frozen=True)
class RobotIndex:
    """Named index maps of one world's block in Newton's flat arrays. World ``w``'s entry ``i`` of an array with
    ``k`` entries per world is at ``w * k + i``.

    * ``joint_names``: the actuated joints in model DOF order (13; 12 without the waist). Their coordinates in
      ``joint_q`` start at ``ROOT_COORDS`` (7: position, quaternion xyzw) and their velocities in ``joint_qd`` at
      ``ROOT_DOFS`` (6: linear, angular), one per joint, in this order.
    * ``spec_joint_dof``: for each of the spec's 13 joints, its joint index within ``joint_names`` or -1 where the
      variant locks it, so that every observation and action keeps the spec's 13-joint layout.
    * ``link_names`` / ``body``: the 18 links in body order.
    """

    ROOT_COORDS = 7
    ROOT_DOFS = 6

    num_worlds: int
    waist: bool
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    coords_per_world: int
    dofs_per_world: int
    bodies_per_world: int
    shapes_per_world: int
    spec_joint_dof: tuple[int, ...]
    foot_shapes: tuple[int, ...]  # per-world shape index of each foot collider, in LEGS order
    shape_body: tuple[int, ...] = field(repr=False)  # per-world body index of every per-world shape

    @classmethod
    def from_model(cls, model: newton.Model, spec: RobotSpec = SPEC) -> RobotIndex:
        n = model.world_count
        names = lambda labels: [lbl.rsplit("/", 1)[-1] for lbl in labels]  # noqa: E731
        bodies = model.body_count // n
        links = names(model.body_label[:bodies])
        jt = model.joint_type.numpy()[: model.joint_count // n]
        joints = [nm for nm, t in zip(names(model.joint_label[: len(jt)]), jt) if t == int(newton.JointType.REVOLUTE)]
        shape_world = model.shape_world.numpy()
        own = np.flatnonzero(shape_world == 0)  # world 0's shapes; every world repeats the same layout
        shape_body = model.shape_body.numpy()[own]
        body_of = {name: i for i, name in enumerate(links)}
        foot_shapes = tuple(
            int(np.flatnonzero(shape_body == body_of[f])[0]) for f in spec_mod.FOOT_LINKS
        )  # relative to world 0's first shape
        return cls(
            num_worlds=n,
            waist=spec_mod.WAIST_JOINT in joints,
            joint_names=tuple(joints),
            link_names=tuple(links),
            coords_per_world=model.joint_coord_count // n,
            dofs_per_world=model.joint_dof_count // n,
            bodies_per_world=bodies,
            shapes_per_world=len(own),
            spec_joint_dof=tuple(joints.index(j) if j in joints else -1 for j in spec.joint_names),
            foot_shapes=foot_shapes,
            shape_body=tuple(int(b) for b in shape_body),
        )

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def body(self, name: str) -> int:
        return self.link_names.index(name)

    def bodies(self, names) -> tuple[int, ...]:
        return tuple(self.body(n) for n in names)

    def joint(self, name: str) -> int:
        """Index of an actuated joint among ``joint_names``; its coordinate is ``ROOT_COORDS + joint(name)``."""
        return self.joint_names.index(name)

    @property
    def foot_bodies(self) -> tuple[int, ...]:
        return self.bodies(spec_mod.FOOT_LINKS)

    @property
    def contact_penalized_bodies(self) -> tuple[int, ...]:
        return self.bodies(spec_mod.CONTACT_PENALIZED_LINKS)

    @property
    def leg_joints(self) -> tuple[tuple[int, int, int], ...]:
        """(collar, hip, knee) joint indices of each leg, in LEGS order."""
        return tuple(
            tuple(self.joint(f"{leg}_{kind}") for kind in spec_mod.LEG_JOINT_KINDS) for leg in spec_mod.LEGS
        )


def solver_kwargs(sim: SimConfig) -> dict:
    return dict(
        use_mujoco_contacts=sim.use_mujoco_contacts,
        solver=sim.solver,
        cone=sim.cone,
        impratio=sim.impratio,
        integrator=sim.integrator,
        iterations=sim.iterations,
        ls_iterations=sim.ls_iterations,
        nconmax=sim.nconmax,
        njmax=sim.njmax,
    )


class World:
    """``num_worlds`` copies of KLEIYN stepped together by SolverMuJoCo on one device, on the ground plane and,
    optionally, a terrain USD (static meshes shared by every world; robots of different worlds never touch).

    ``origins`` (worlds x 3) places each world's waist; ``folds`` and ``stances`` (worlds) shape its starting pose
    (robot.spawn_pose: waist fold, feet fore/aft of the waist), as a terrain cell's table prescribes. By default
    every world starts at the terrain's first cell (or above the world origin on flat ground) in the default pose.
    ``cell_boxes`` (worlds x boxes x 7, rows as ``terrain.BOX_FIELDS``) gives each world static boxes of its own
    instead (``terrain.cell_boxes``: a chimney cell for MuJoCo's own collision). ``step()`` advances one control
    period. ``control.joint_target_q`` holds the PD targets (coordinate layout); ``state_0`` is always the current
    state (the same object after every step, so torch views of it stay valid).
    """

    def __init__(
        self,
        num_worlds: int,
        device: str | None = None,
        *,
        waist: bool = True,
        sim: SimConfig | None = None,
        terrain: Path | str | None = None,
        origins: np.ndarray | None = None,
        folds: np.ndarray | None = None,
        stances: np.ndarray | None = None,
        ground_friction: float = TERRAIN_FRICTION,
        gravity: float = 9.81,
        robot_usd: Path = ROBOT_USD,
        cell_boxes: np.ndarray | None = None,
        contact_forces: bool = False,
        actuator_torques: bool = True,
    ):
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
        self.device = resolve_device(device)
        self.num_worlds = num_worlds
        robot = robot_builder(waist, robot_usd, gravity=gravity)
        ground = newton.ModelBuilder.ShapeConfig(mu=ground_friction)
        box_shapes = []  # per-world terrain: static boxes in each world (placeholders here, placed below)
        if cell_boxes is not None:
            cell_boxes = np.asarray(cell_boxes, dtype=np.float64)
            if cell_boxes.ndim != 3 or cell_boxes.shape[0] != num_worlds or cell_boxes.shape[2] != 7:
                raise ValueError(f"cell_boxes must have shape ({num_worlds}, boxes, 7), got {cell_boxes.shape}")
            box_shapes = [robot.add_shape_box(-1, cfg=ground, label=f"cell_box_{k}")
                          for k in range(cell_boxes.shape[1])]
        scene = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, -gravity))
        SolverMuJoCo.register_custom_attributes(scene)
        per_world = robot.shape_count
        scene.replicate(robot, num_worlds)  # all worlds share one space; they never collide with each other
        self.cell_box_shapes = tuple(box_shapes)  # per-world shape index of each box, within its world's block
        if box_shapes:
            poses = box_poses(cell_boxes)
            for w in range(num_worlds):
                for k, local in enumerate(box_shapes):
                    i = w * per_world + local
                    scene.shape_transform[i] = wp.transform(poses[w, k, :3], poses[w, k, 3:])
                    scene.shape_scale[i] = tuple(cell_boxes[w, k, 4:])
        scene.add_ground_plane(cfg=ground, label="ground")
        self.terrain = None
        if terrain is not None:
            terrain = Path(terrain)
            if not terrain.is_file():
                raise FileNotFoundError(f"terrain USD not found: {terrain}")
            self.terrain = read_cell_table(terrain)
            scene.add_usd(str(terrain))  # static meshes, outside any world: shared by all
        has_meshes = any(t == newton.GeoType.MESH for t in scene.shape_type)
        sim = sim or SimConfig()
        if sim.use_mujoco_contacts is None:
            # MuJoCo's own collision treats a mesh as its convex hull, which fills a chimney: meshes need Newton's.
            sim = replace(sim, use_mujoco_contacts=not has_meshes)
        elif sim.use_mujoco_contacts and has_meshes:
            raise ValueError("terrain meshes need Newton's collision pipeline (SimConfig.use_mujoco_contacts=False)")
        self.sim = sim
        if origins is None:
            first = self.terrain.origins[0] if self.terrain is not None else (0.0, 0.0, STANDING_HEIGHT)
            origins = np.tile(np.asarray(first, dtype=np.float64), (num_worlds, 1))
        origins = np.asarray(origins, dtype=np.float64)
        if origins.shape != (num_worlds, 3):
            raise ValueError(f"origins must have shape ({num_worlds}, 3), got {origins.shape}")
        folds = np.zeros(num_worlds) if folds is None else np.asarray(folds, dtype=np.float64)
        stances = np.full(num_worlds, spec_mod.HIP_X) if stances is None else np.asarray(stances, dtype=np.float64)
        if folds.shape != (num_worlds,) or stances.shape != (num_worlds,):
            raise ValueError(f"folds and stances must have shape ({num_worlds},), got {folds.shape}, {stances.shape}")
        if not waist and np.any(folds != 0.0):
            raise ValueError("the no-waist robot cannot fold its torso: it does not fit chimneys this narrow")
        # Both collision modes: MuJoCo's detects pairs within the gap too (inactive, no force, but collided and stored).
        scene.shape_gap = [self.sim.contact_gap] * len(scene.shape_gap)
        with wp.ScopedDevice(self.device):
            self.model = scene.finalize(device=self.device)
            self.index = RobotIndex.from_model(self.model)
            worlds, first = np.unique(self.model.shape_world.numpy(), return_index=True)
            self.first_shape = first[worlds >= 0]  # where each world's block of shapes starts (global ones: world -1)
            spawn = self.spawn_joint_q(origins, folds, stances).ravel()
            self.model.joint_q.assign(spawn)
            self.model.joint_target_q.assign(spawn)  # PD-held in the spawn pose until told otherwise
            self.solver = SolverMuJoCo(self.model, **solver_kwargs(self.sim))
            # The iteration caps are a speed choice: reaching them is no news worth a line per step (the kernels
            # print it). Buffer overflows, which lose contacts or constraints, still warn.
            from mujoco_warp import OverflowType  # noqa: PLC0415

            opt = self.solver.mjw_model.opt
            opt.warn_overflow = int(opt.warn_overflow) & ~int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()
            newton.eval_fk(self.model, self.model.joint_q, self.model.joint_qd, self.state_0)
            self.collision_pipeline = None  # runs collision detection (Newton's contacts) every substep
            self.contacts = None
            if not self.sim.use_mujoco_contacts:
                per_world = lambda v: None if v is None else v * num_worlds  # noqa: E731
                self.collision_pipeline = newton.CollisionPipeline(
                    self.model, broad_phase=self.sim.broad_phase, verify_buffers=False,
                    rigid_contact_max=per_world(self.sim.rigid_contact_max_per_world),
                    max_triangle_pairs=per_world(self.sim.max_triangle_pairs_per_world),
                )
                self.contacts = self.collision_pipeline.contacts()
            elif contact_forces:
                # MuJoCo finds the contacts; this buffer only receives them so that their forces can be read.
                export = newton.CollisionPipeline(
                    self.model, rigid_contact_max=self.solver.get_max_contact_count(), soft_contact_max=0
                )
                self.contacts = export.contacts()
            kinds = set()
            if actuator_torques:  # MuJoCo's position actuators' torques (an env applying its own sees them zero)
                kinds.add(SolverMuJoCo.ObservableKind.QFRC_ACTUATOR)
            if contact_forces:
                kinds.add(SolverMuJoCo.ObservableKind.CONTACT_F)
            # Written on the last substep of each control step: applied joint torques (after the effort clip) and
            # contact forces, as asked for.
            self.observables = self.solver.observables(kinds, contacts=self.contacts)
        self.graph = None

    def spawn_joint_q(self, origins: np.ndarray, folds: np.ndarray, stances: np.ndarray) -> np.ndarray:
        """Coordinates (worlds x coords) of the starting poses (robot.spawn_pose) at ``origins``."""
        idx = self.index
        q = np.zeros((len(origins), idx.coords_per_world))
        q[:, :3] = origins
        for w, (fold, foot_x) in enumerate(zip(folds, stances)):
            pose, pitch = spec_mod.spawn_pose(float(fold), float(foot_x))
            q[w, 3:7] = (0.0, np.sin(pitch / 2), 0.0, np.cos(pitch / 2))  # about y, xyzw
            for name in idx.joint_names:
                q[w, RobotIndex.ROOT_COORDS + idx.joint(name)] = pose[name]
        return q

    def braced_joint_q(self, origins: np.ndarray, gaps: np.ndarray) -> np.ndarray:
        """Coordinates (worlds x coords) of a braced stance at ``origins`` (the waist's position): level, torso
        straight, every foot touching its wall of a chimney ``gaps`` wide (robot.braced_pose)."""
        idx = self.index
        q = np.zeros((len(origins), idx.coords_per_world))
        q[:, :3] = origins
        q[:, 6] = 1.0  # identity orientation, xyzw
        for w, gap in enumerate(gaps):
            pose = spec_mod.braced_pose(float(gap))
            for name in idx.joint_names:
                q[w, RobotIndex.ROOT_COORDS + idx.joint(name)] = pose[name]
        return q

    # -- stepping ----------------------------------------------------------------------------------------------
    def simulate(self, substep=None) -> None:
        """One control period of physics: ``substeps`` solver steps, eagerly. ``substep()``, if given, runs before
        each solver step, after the forces are cleared (where per-substep control and wrenches go)."""
        n, dt = self.sim.substeps, self.sim.dt
        for i in range(n):
            self.state_0.clear_forces()
            if substep is not None:
                substep()
            if self.collision_pipeline is not None:
                self.collision_pipeline.collide(self.state_0, self.contacts)
            obs = self.observables if i == n - 1 else None
            self.solver.step(self.state_0, self.state_1, self.control, self.contacts, dt, observables=obs)
            if i == n - 1 and n % 2 == 1:
                self.state_0.assign(self.state_1)  # odd count: copy back so state_0 stays the same object
            else:
                self.state_0, self.state_1 = self.state_1, self.state_0

    @property
    def can_capture(self) -> bool:
        return self.sim.use_graph and (self.device.is_cpu or self.device.is_mempool_enabled)

    def capture(self, fn=None, keep=()) -> None:
        """Record ``fn`` (default: ``simulate``) as a graph; ``step()`` then replays it. ``fn`` runs once eagerly
        first (compiling its kernels and creating the solver's lazy buffers); the states, the control, the arrays in
        ``keep`` and the solver's per-world buffers are then put back as they were, so capturing does not advance
        the simulation and a replayed step equals an eager one."""
        fn = fn or self.simulate
        self._step_fn = fn
        if not self.can_capture:
            self.graph = None
            return
        with wp.ScopedDevice(self.device):
            arrays = [a for obj in (self.state_0, self.state_1, self.control) for a in vars(obj).values()
                      if isinstance(a, wp.array)] + list(keep)
            saved = [wp.clone(a) for a in arrays]
            fn()
            for a, b in zip(arrays, saved):
                wp.copy(a, b)
            self.solver.reset(self.state_0, flags=newton.StateFlags.NONE)  # warm starts and applied forces
            with wp.ScopedCapture() as capture:
                fn()
        self.graph = capture.graph

    def step(self) -> None:
        """Advance one control period (replaying the captured graph if there is one)."""
        if self.graph is not None:
            wp.capture_launch(self.graph)
        else:
            with wp.ScopedDevice(self.device):
                getattr(self, "_step_fn", self.simulate)()

    # -- views -------------------------------------------------------------------------------------------------
    def joint_q(self) -> np.ndarray:
        """Host copy of the current coordinates, shape (worlds, coords_per_world). For tests and tools only."""
        return self.state_0.joint_q.numpy().reshape(self.num_worlds, -1).copy()  # .numpy() is a view on the CPU

    def joint_qd(self) -> np.ndarray:
        return self.state_0.joint_qd.numpy().reshape(self.num_worlds, -1).copy()

    @property
    def joint_torque(self) -> wp.array:
        """Applied generalized forces of the last substep, ``dofs_per_world`` per world (root DOFs are zero)."""
        return self.observables.qfrc_actuator

    def body_q(self) -> np.ndarray:
        """Host copy of every link's world transform (px py pz qx qy qz qw), shape (worlds, links, 7)."""
        return self.state_0.body_q.numpy().reshape(self.num_worlds, self.index.bodies_per_world, 7).copy()
