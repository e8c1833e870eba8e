"""The KLEIYN robot specification: the one source of truth for its geometry, masses, joints, motors and pose.

Everything else is derived from this module: the USD asset (``kleiyn_newton.assets.robot``), the index maps of
``kleiyn_newton.world``, observation sizes, and the tests' expectations.

Sources: the KLEIYN paper (Yoneda et al. 2025) and the MEVIUS robot its legs derive from (haraduka/mevius,
models/mevius.urdf and mevius.xml). Values neither source publishes are marked ``CHOICE`` with the reason.

Frames and conventions
----------------------
* x forward (from the back body towards the front body), y left, z up. In the chimney the x axis spans the gap
  between the two walls: front feet brace on the +x wall, hind feet on the -x wall.
* Both body links have their frame origin on the waist axis; the front body extends to +x, the back body to -x.
  The front body is the articulation root (it carries the IMU), so the root position *is* the waist position,
  which the paper takes as the robot position p.
* The robot is authored at zero joint angles (legs straight down); :data:`DEFAULT_JOINT_POS` is the standing pose.
* Joint sign conventions (right-handed rotation about the joint axis, axes parallel to the body frame):
    - collar (axis x): positive rolls the leg towards +y, i.e. outward for left legs, inward for right legs;
    - hip (axis y): positive swings the foot backwards (-x), negative forwards (+x);
    - knee (axis y): front knees bend to negative angles, hind knees to positive ones (the ANYmal-like layout:
      all knees point towards the waist), so a knee angle of larger magnitude is a more flexed knee;
    - waist (axis y; the back body is the child of the front body): positive raises the back body's far end
      relative to the front body, folding the torso into a "V" (the waist drops below both ends, which is how it
      sags under its own weight); negative arches it into a "Lambda". Folding either way shortens the torso.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

# ---------------------------------------------------------------------------------------------------------------------
# Motors
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Motor:
    """A joint actuator; all values at the joint (after the gearbox)."""

    name: str
    gear_ratio: float
    peak_torque: float  # [N m]
    rated_torque: float  # [N m], continuous
    no_load_speed: float  # [rad/s], where the torque-speed line reaches zero torque
    armature: float  # [kg m^2], rotor inertia reflected through the gearbox


AK70_10 = Motor(
    name="AK70-10",
    gear_ratio=10.0,
    peak_torque=24.8,  # T-Motor datasheet (the paper rounds to 25 N m)
    rated_torque=10.0,
    no_load_speed=15.5,  # 148 rpm at 24 V
    armature=4.14e-3,  # MEVIUS MJCF
)

AK10_9 = Motor(
    name="AK10-9",
    gear_ratio=9.0,
    peak_torque=48.0,
    rated_torque=18.0,
    no_load_speed=23.0,  # about 220 rpm at 24 V
    # CHOICE: not published. Its rotor (larger stator than the AK70-10's 4.14e-5 kg m^2) taken as 1.0e-4 kg m^2,
    # reflected through 9^2.
    armature=1.0e-4 * 9.0**2,
)

# ---------------------------------------------------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Collider:
    """A collision shape in its link's frame. ``kind`` is "box" (``size`` = full extents), "sphere" (``radius``),
    "capsule" or "cylinder" (``radius``, ``length`` of the straight part, along ``axis``)."""

    kind: str
    pos: Vec3 = (0.0, 0.0, 0.0)
    size: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    axis: str = "Z"


@dataclass(frozen=True)
class Link:
    """A rigid link. ``inertia`` holds the principal moments about the centre of mass, with the principal axes
    aligned with the link frame."""

    name: str
    mass: float  # [kg]
    com: Vec3  # [m], in the link frame
    inertia: Vec3  # [kg m^2]
    colliders: tuple[Collider, ...]
    material: str  # a key of MATERIALS
    color: Vec3  # display colour (RGB, 0..1)


@dataclass(frozen=True)
class Joint:
    """A joint between two links. ``origin`` is the child frame's origin in the parent frame at zero angle;
    joint frames are not rotated. ``axis`` is None for a fixed joint."""

    name: str
    parent: str
    child: str
    origin: Vec3
    axis: str | None = None
    lower: float = 0.0  # [rad]
    upper: float = 0.0  # [rad]
    default: float = 0.0  # [rad], the standing pose
    motor: Motor | None = None
    kp: float = 0.0  # [N m / rad], PD gain of the motor driver's position loop
    kd: float = 0.0  # [N m s / rad]

    @property
    def actuated(self) -> bool:
        return self.axis is not None


@dataclass(frozen=True)
class Material:
    friction: float
    # MuJoCo combines the friction of two touching geoms by max(); the geom of higher priority wins outright, and
    # with it its contact softness (solref, solimp). Feet get priority 1 so that their (randomised) friction and
    # their stiffness act, whatever the terrain has.
    priority: int
    solref: tuple[float, float] | None = None  # MuJoCo (time constant [s], damping ratio); None: MuJoCo's default
    solimp: tuple[float, ...] | None = None  # MuJoCo impedance (d0, dwidth, width, midpoint, power)


MATERIALS = {
    # Nominal foot friction; training randomises it in [0.7, 0.95] (paper). CHOICE: 0.8, the static bracing model's.
    # CHOICE: stiffer foot contacts than MuJoCo's default (0.02 s; 0.9..0.95): a 20 mm foot on a light leg sank
    # 2-4 mm standing and over 20 mm wedged in the U, deep enough to slip inside a one-sided wall mesh. A 0.01 s
    # time constant (MuJoCo's floor of two 5 ms steps) with impedance up to 0.99 keeps it under 1 mm.
    "foot": Material(friction=0.8, priority=1, solref=(0.01, 1.0), solimp=(0.95, 0.99, 0.001, 0.5, 2.0)),
    # CHOICE: aluminium body and leg links against terrain.
    "structure": Material(friction=0.5, priority=0),
}

# -- whole robot (paper) --
TOTAL_MASS = 18.0  # [kg]
STANDING_HEIGHT = 0.40  # [m], waist (robot position p) above the floor in the standing pose
BODY_LINK_SIZE: Vec3 = (0.38, 0.20, 0.10)  # [m] each of the two identical boxes; 2 x 0.38 = the 760 mm body length
# CHOICE: width 0.20 m as MEVIUS's body, height 0.10 m (sheet-metal box holding a PC and a battery).

# -- legs (MEVIUS) --
THIGH_LENGTH = 0.250  # hip to knee, along -z at zero angle
CALF_LENGTH = 0.235  # knee to foot centre
FOOT_RADIUS = 0.020  # CHOICE: between MEVIUS's URDF (0.025) and MJCF (0.019) spheres
COLLAR_Y = 0.072  # collar axis from the centre line
COLLAR_TO_HIP: Vec3 = (0.0555, 0.01205, 0.0)  # for the front-left leg; mirrored for the others
HIP_TO_KNEE_Y = 0.06555
# CHOICE: hip axes 0.33 m fore and aft of the waist, at the body's mid-height, so that the hip motor (a 0.05 m
# radius cylinder around the hip axis, as on MEVIUS) ends flush with the outer end of its body link: the 760 mm
# body length is then the whole torso length, which is what keeps the straight robot out of a 750 mm chimney.
HIP_X = 0.33
HIP_MOTOR_RADIUS = 0.05
HIP_MOTOR_LENGTH = 0.08

SCAPULA_MASS, SCAPULA_INERTIA = 0.7924, (6.64e-4, 9.48e-4, 6.24e-4)
THIGH_MASS, THIGH_INERTIA = 1.2804, (4.66e-3, 5.15e-3, 7.33e-4)
CALF_MASS, CALF_INERTIA = 0.1015, (5.18e-4, 5.20e-4, 9.3e-6)
FOOT_MASS = 0.05

LEGS = ("FL", "FR", "BL", "BR")  # the paper's D = {fl, fr, bl, br}; also the order of legs in every array
LEG_SIGNS = {"FL": (1.0, 1.0), "FR": (1.0, -1.0), "BL": (-1.0, 1.0), "BR": (-1.0, -1.0)}  # (x: front +, y: left +)

# -- joint ranges [rad] --
COLLAR_RANGE = (-0.7854, 0.7854)  # MEVIUS
# CHOICE: MEVIUS's hip range is [0, pi/2] (all knees backward, feet under the body). Bracing needs the thigh swung
# forward of vertical (about -1.0 rad for a horizontal strut of 0.4 m, down to -1.7 rad with the foot above the
# hip), so the front hip gets [-2.0, pi/2]; the hind legs mirror it.
FRONT_HIP_RANGE = (-2.0, 1.5708)
FRONT_KNEE_RANGE = (-2.8745, -1.08)  # MEVIUS; mirrored (sign-flipped) for the hind knees
# CHOICE: +-1.0 rad (57 deg). Between 750 mm walls the torso must fold by 0.9 rad before the outer corners of its
# 0.10 m high boxes clear the walls (see torso_half_length), so the range must exceed that.
WAIST_RANGE = (-1.0, 1.0)

# -- PD gains of the motor drivers' position loop --
# CHOICE: MEVIUS (15.5 kg) uses Kp collar/hip/knee 50/50/30 N m/rad, Kd 2/2/0.5. Under KLEIYN's 18 kg its knees
# then sag 0.17 rad and the waist sinks 3 cm below its standing height; hip and knee Kp 60 (Kd 2 / 1) keep it
# within 2 cm. A starting point for bracing, tuned in training.
LEG_KP = {"collar": 50.0, "hip": 60.0, "knee": 60.0}
LEG_KD = {"collar": 2.0, "hip": 2.0, "knee": 1.0}
# CHOICE: the waist carries both halves' bracing moments (about twice a leg joint's, paper): twice the hip gains.
WAIST_KP, WAIST_KD = 120.0, 4.0

# -- control (MEVIUS) --
ACTION_SCALE = 0.5  # [rad]; a joint target is default + ACTION_SCALE * action
CONTROL_DT = 0.02  # [s], 50 Hz policy
SIM_SUBSTEPS = 4  # physics steps per control step (5 ms)


def leg_ik(back: float, drop: float) -> tuple[float, float]:
    """Hip and knee angles of a front leg (collar at zero) whose foot centre sits ``back`` behind and ``drop`` below
    its hip axis: planar two-link inverse kinematics, knee bent negative. Hind legs use the negated angles with
    ``back`` measured forward (their mirror image)."""
    reach = math.hypot(back, drop)
    cos_k = (reach**2 - THIGH_LENGTH**2 - CALF_LENGTH**2) / (2.0 * THIGH_LENGTH * CALF_LENGTH)
    if not -1.0 <= cos_k <= 1.0:
        raise ValueError(f"a foot {back:.3f} m behind and {drop:.3f} m below the hip is out of the leg's reach")
    knee = math.acos(cos_k)
    # The thigh leans back by the foot's own direction plus the angle between the hip-foot line and the thigh.
    hip = math.atan2(back, drop) + math.asin(CALF_LENGTH * math.sin(knee) / reach)
    return hip, -knee


# A braced stance between vertical walls: each foot this far below its hip (near the torque model's curve C, about
# 10 N m per leg for 0.10-0.20 m from hip to wall: docs/results.md), reaching out along the body to its wall.
BRACE_DROP = 0.22  # [m]


def braced_leg_angles(gap: float) -> tuple[float, float]:
    """Hip and knee angles of a front leg (collar at zero; hind legs negated) whose foot touches its wall of a chimney
    ``gap`` wide, BRACE_DROP below the hip, with the torso straight and centred between the walls."""
    return leg_ik(-(gap / 2.0 - FOOT_RADIUS - HIP_X), BRACE_DROP)


def standing_leg_angles(height: float = STANDING_HEIGHT) -> tuple[float, float]:
    """The default stance: each foot straight below its hip, the waist (level with the hips) at ``height``."""
    return leg_ik(0.0, height - FOOT_RADIUS)


def torso_half_length(fold: float) -> float:
    """Half the horizontal extent of the torso folded into a "V" by waist angle ``fold`` (each half pitched by
    fold / 2): the outer end of a body box reaches L cos(a) + (H / 2) sin(a) from the waist."""
    a = abs(fold) / 2.0
    return BODY_LINK_SIZE[0] * math.cos(a) + BODY_LINK_SIZE[2] / 2.0 * math.sin(a)


def fold_to_fit(gap: float, clearance: float = 0.01) -> float:
    """Smallest waist fold (positive, a "V") that gets the torso between walls ``gap`` apart with ``clearance`` on
    each side; 0 when the straight torso fits. Raises ValueError when not even the waist's limit is enough."""
    half = gap / 2.0 - clearance
    if torso_half_length(0.0) <= half:
        return 0.0
    lo, hi = 0.0, WAIST_RANGE[1]
    if torso_half_length(hi) > half:
        raise ValueError(f"a {gap:.3f} m gap is too narrow for the torso even folded to the waist limit")
    for _ in range(60):  # bisection: torso_half_length decreases with the fold over this range
        mid = (lo + hi) / 2.0
        lo, hi = (mid, hi) if torso_half_length(mid) > half else (lo, mid)
    return hi


def _box_inertia(mass: float, size: Vec3) -> Vec3:
    a, b, c = size
    return (mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0, mass * (a * a + b * b) / 12.0)


def _mirror(v: Vec3, sx: float, sy: float) -> Vec3:
    return (sx * v[0], sy * v[1], v[2])


@dataclass(frozen=True)
class RobotSpec:
    """The whole robot: links in the simulator's body order, joints in its joint order (depth-first from the root,
    children in authoring order), so that ``actuated_joints`` is the documented DOF order."""

    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    root: str

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

    @property
    def actuated_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.actuated)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints: the order of actions, joint observations and torques."""
        return tuple(j.name for j in self.actuated_joints)

    @property
    def total_mass(self) -> float:
        return sum(link.mass for link in self.links)

    @property
    def body_length(self) -> float:
        return 2.0 * BODY_LINK_SIZE[0]

    def link(self, name: str) -> Link:
        return next(link for link in self.links if link.name == name)

    def joint(self, name: str) -> Joint:
        return next(j for j in self.joints if j.name == name)

    @property
    def default_joint_pos(self) -> tuple[float, ...]:
        return tuple(j.default for j in self.actuated_joints)


# Named link sets of the paper.
BODY_LINKS = ("front_body", "back_body")
FOOT_LINKS = tuple(f"{leg}_foot" for leg in LEGS)
# P: links penalised for touching anything (reward "collision").
CONTACT_PENALIZED_LINKS = BODY_LINKS + tuple(f"{leg}_scapula" for leg in LEGS)
WAIST_JOINT = "waist"
LEG_JOINT_KINDS = ("collar", "hip", "knee")


def _leg(leg: str, body: str, hip_default: float, knee_default: float) -> tuple[list[Link], list[Joint]]:
    sx, sy = LEG_SIGNS[leg]
    front = sx > 0
    scapula = Link(
        name=f"{leg}_scapula",
        mass=SCAPULA_MASS,
        com=_mirror((0.0516, 0.0119, 0.0), sx, sy),  # MEVIUS
        inertia=SCAPULA_INERTIA,
        # The hip motor, a cylinder around the hip axis (MEVIUS's scapula collision geom).
        colliders=(
            Collider(
                "cylinder",
                pos=_mirror((COLLAR_TO_HIP[0], 0.03, 0.0), sx, sy),
                radius=HIP_MOTOR_RADIUS,
                length=HIP_MOTOR_LENGTH,
                axis="Y",
            ),
        ),
        material="structure",
        color=(0.25, 0.25, 0.28),
    )
    thigh = Link(
        name=f"{leg}_thigh",
        mass=THIGH_MASS,
        com=_mirror((-0.0046, 0.045, -0.046), sx, sy),  # MEVIUS (knee motor near the hip), mirrored for hind legs
        inertia=THIGH_INERTIA,
        # CHOICE: the thigh as a 25 mm radius capsule from hip to knee in the plane of the calf.
        colliders=(
            Collider("capsule", pos=(0.0, sy * HIP_TO_KNEE_Y, -THIGH_LENGTH / 2), radius=0.025, length=0.20),
        ),
        material="structure",
        color=(0.80, 0.45, 0.15),
    )
    calf = Link(
        name=f"{leg}_calf",
        mass=CALF_MASS,
        # CHOICE: MEVIUS's MJCF calf merges the foot (0.1515 kg, COM 0.150 m below the knee); without the 0.05 kg
        # foot the calf's own COM lies 0.108 m below the knee.
        com=(0.0, 0.0, -0.108),
        inertia=CALF_INERTIA,
        # CHOICE: a 12 mm radius capsule (MEVIUS: 10 mm cylinder) that stops short of the foot sphere.
        colliders=(Collider("capsule", pos=(0.0, 0.0, -0.11), radius=0.012, length=0.19),),
        material="structure",
        color=(0.75, 0.75, 0.78),
    )
    r = FOOT_RADIUS
    foot = Link(
        name=f"{leg}_foot",
        mass=FOOT_MASS,
        com=(0.0, 0.0, 0.0),
        inertia=(0.4 * FOOT_MASS * r * r,) * 3,  # solid sphere
        colliders=(Collider("sphere", radius=r),),
        material="foot",
        color=(0.1, 0.1, 0.1),
    )
    hip_range = FRONT_HIP_RANGE if front else (-FRONT_HIP_RANGE[1], -FRONT_HIP_RANGE[0])
    knee_range = FRONT_KNEE_RANGE if front else (-FRONT_KNEE_RANGE[1], -FRONT_KNEE_RANGE[0])
    hip_q, knee_q = (hip_default, knee_default) if front else (-hip_default, -knee_default)
    chain = (  # kind, parent, child, origin in the parent frame, axis, range, default angle
        ("collar", body, scapula.name, (sx * (HIP_X - COLLAR_TO_HIP[0]), sy * COLLAR_Y, 0.0), "X", COLLAR_RANGE, 0.0),
        ("hip", scapula.name, thigh.name, _mirror(COLLAR_TO_HIP, sx, sy), "Y", hip_range, hip_q),
        ("knee", thigh.name, calf.name, (0.0, sy * HIP_TO_KNEE_Y, -THIGH_LENGTH), "Y", knee_range, knee_q),
    )
    joints = [
        Joint(f"{leg}_{kind}", parent, child, origin=origin, axis=axis, lower=lo_hi[0], upper=lo_hi[1], default=q,
              motor=AK70_10, kp=LEG_KP[kind], kd=LEG_KD[kind])
        for kind, parent, child, origin, axis, lo_hi, q in chain
    ]
    joints.append(Joint(f"{leg}_foot_fixed", calf.name, foot.name, origin=(0.0, 0.0, -CALF_LENGTH)))
    return [scapula, thigh, calf, foot], joints


def build_spec() -> RobotSpec:
    hip_q, knee_q = standing_leg_angles()
    leg_parts = {leg: _leg(leg, "front_body" if LEG_SIGNS[leg][0] > 0 else "back_body", hip_q, knee_q) for leg in LEGS}
    leg_mass = sum(link.mass for links, _ in leg_parts.values() for link in links)
    # CHOICE: the paper's two identical body links share what the 18 kg leaves after the legs (the waist motor is
    # counted in the back body's share but not moved off its centre).
    body_mass = (TOTAL_MASS - leg_mass) / 2.0

    def body(name: str, sx: float, color: Vec3) -> Link:
        centre = (sx * BODY_LINK_SIZE[0] / 2.0, 0.0, 0.0)
        return Link(
            name=name,
            mass=body_mass,
            com=centre,
            inertia=_box_inertia(body_mass, BODY_LINK_SIZE),  # CHOICE: a uniform box
            colliders=(Collider("box", pos=centre, size=BODY_LINK_SIZE),),
            material="structure",
            color=color,
        )

    front, back = body("front_body", 1.0, (0.85, 0.85, 0.88)), body("back_body", -1.0, (0.70, 0.72, 0.78))
    waist = Joint(
        WAIST_JOINT,
        "front_body",
        "back_body",
        origin=(0.0, 0.0, 0.0),
        axis="Y",
        lower=WAIST_RANGE[0],
        upper=WAIST_RANGE[1],
        default=0.0,
        motor=AK10_9,
        kp=WAIST_KP,
        kd=WAIST_KD,
    )
    # Simulator order: depth-first from the root (front body), children in authoring order: FL, FR, then the waist
    # to the back body and its BL, BR legs. So the DOFs run front legs, waist, hind legs: along the body.
    links, joints = [front], []
    for leg in ("FL", "FR"):
        links += leg_parts[leg][0]
        joints += leg_parts[leg][1]
    links.append(back)
    joints.append(waist)
    for leg in ("BL", "BR"):
        links += leg_parts[leg][0]
        joints += leg_parts[leg][1]
    return RobotSpec(links=tuple(links), joints=tuple(joints), root="front_body")


SPEC = build_spec()
NUM_JOINTS = len(SPEC.actuated_joints)  # 13
NUM_LINKS = len(SPEC.links)  # 18
JOINT_NAMES = SPEC.joint_names
LINK_NAMES = SPEC.link_names
DEFAULT_JOINT_POS = SPEC.default_joint_pos


def _rotation(axis: str, angle: float):
    import numpy as np  # noqa: PLC0415

    c, s_ = math.cos(angle), math.sin(angle)
    if axis == "X":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])
    return np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])  # "Y"


def link_frames(joint_pos: dict[str, float] | None = None, root_pitch: float = 0.0, spec: RobotSpec = SPEC):
    """Forward kinematics in numpy: position and rotation matrix of every link frame relative to the root frame's
    origin (the waist), for the given joint angles (default pose where omitted) and a root pitched about y."""
    import numpy as np  # noqa: PLC0415

    q = dict(zip(spec.joint_names, spec.default_joint_pos))
    q.update(joint_pos or {})
    frames = {spec.root: (np.zeros(3), _rotation("Y", root_pitch))}
    for j in spec.joints:
        p, r = frames[j.parent]
        frames[j.child] = (p + r @ np.asarray(j.origin), r @ _rotation(j.axis, q[j.name]) if j.axis else r)
    return frames


def _legs_pose(hip: float, knee: float) -> dict[str, float]:
    """The default pose with every front leg at (hip, knee) and the hind legs at their mirror image."""
    q = dict(zip(SPEC.joint_names, SPEC.default_joint_pos))
    for leg in LEGS:
        sx = LEG_SIGNS[leg][0]
        q[f"{leg}_hip"], q[f"{leg}_knee"] = sx * hip, sx * knee
    return q


def stance_pose(foot_x: float, height: float = STANDING_HEIGHT) -> dict[str, float]:
    """Joint angles that put the feet at +-``foot_x`` fore and aft of the waist (collars at zero), ``height`` - the
    foot radius below it: planar two-link inverse kinematics, knees bent their documented way."""
    return _legs_pose(*leg_ik(HIP_X - foot_x, height - FOOT_RADIUS))  # the foot sits inward of its hip


def braced_pose(gap: float) -> dict[str, float]:
    """Joint angles of the braced stance in a chimney ``gap`` wide (braced_leg_angles; collars and waist at zero)."""
    return _legs_pose(*braced_leg_angles(gap))


def spawn_pose(fold: float = 0.0, foot_x: float = HIP_X) -> tuple[dict[str, float], float]:
    """A standing pose to start from: (joint angles, root pitch). ``foot_x`` narrows the stance (stance_pose);
    ``fold`` folds the torso into a "V" by that waist angle: the root (front body) pitches nose-up by fold / 2 so
    that both halves tilt symmetrically, and every hip turns the other way by as much, keeping the legs as they
    were relative to the ground."""
    q = stance_pose(foot_x)
    q[WAIST_JOINT] = fold
    for leg in LEGS:
        # Front body pitched by -fold/2 (nose up), back body by +fold/2: each hip compensates its body's pitch.
        q[f"{leg}_hip"] += LEG_SIGNS[leg][0] * fold / 2.0
    return q, -fold / 2.0
