"""Author the KLEIYN robot as USD (UsdPhysics schemas that Newton's ``add_usd`` imports) from the robot spec.

The stage holds one articulation, ``/kleiyn``, authored at zero joint angles with the root standing on straight
legs. A variant set ``waist`` selects the waist joint: ``active`` (a driven revolute joint, the default) or
``locked`` (a fixed joint in the same frames: the paper's no-waist ablation; every other prim is shared).
"""

from __future__ import annotations

import math
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

from kleiyn_newton.robot import (
    CALF_LENGTH,
    FOOT_RADIUS,
    MATERIALS,
    SPEC,
    THIGH_LENGTH,
    WAIST_JOINT,
    Collider,
    Joint,
    Link,
    RobotSpec,
)

ROBOT_PRIM = "/kleiyn"
WAIST_VARIANT_SET = "waist"
WAIST_VARIANTS = ("active", "locked")
# Root height of the authored (zero-angle) pose: the straight legs' feet just touch z = 0.
AUTHORED_ROOT_HEIGHT = THIGH_LENGTH + CALF_LENGTH + FOOT_RADIUS
DEG = 180.0 / math.pi


def _vec3f(v) -> Gf.Vec3f:
    return Gf.Vec3f(*(float(x) for x in v))


def link_positions(spec: RobotSpec, root_pos=(0.0, 0.0, AUTHORED_ROOT_HEIGHT)) -> dict[str, tuple]:
    """World positions of every link frame at zero joint angles (joint frames are unrotated, so origins add)."""
    pos = {spec.root: tuple(root_pos)}
    for j in spec.joints:  # parents precede children in spec order
        p = pos[j.parent]
        pos[j.child] = tuple(p[i] + j.origin[i] for i in range(3))
    return pos


def _define_materials(stage: Usd.Stage) -> dict[str, UsdShade.Material]:
    UsdGeom.Scope.Define(stage, f"{ROBOT_PRIM}/materials")
    out = {}
    for name, m in MATERIALS.items():
        mat = UsdShade.Material.Define(stage, f"{ROBOT_PRIM}/materials/{name}")
        api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
        api.CreateStaticFrictionAttr(m.friction)
        api.CreateDynamicFrictionAttr(m.friction)
        api.CreateRestitutionAttr(0.0)
        out[name] = mat
    return out


def _define_collider(stage: Usd.Stage, path: str, c: Collider, link: Link, material: UsdShade.Material) -> None:
    if c.kind == "box":
        g = UsdGeom.Cube.Define(stage, path)
        g.CreateSizeAttr(1.0)
        xf = UsdGeom.Xformable(g)
        xf.AddTranslateOp().Set(Gf.Vec3d(*c.pos))
        xf.AddScaleOp().Set(_vec3f(c.size))
    else:
        if c.kind == "sphere":
            g = UsdGeom.Sphere.Define(stage, path)
            g.CreateRadiusAttr(c.radius)
        elif c.kind == "capsule":
            g = UsdGeom.Capsule.Define(stage, path)
            g.CreateRadiusAttr(c.radius)
            g.CreateHeightAttr(c.length)  # the straight part, between the hemisphere centres
            g.CreateAxisAttr(c.axis)
        elif c.kind == "cylinder":
            g = UsdGeom.Cylinder.Define(stage, path)
            g.CreateRadiusAttr(c.radius)
            g.CreateHeightAttr(c.length)
            g.CreateAxisAttr(c.axis)
        else:
            raise ValueError(f"unknown collider kind {c.kind!r} on link {link.name}")
        UsdGeom.Xformable(g).AddTranslateOp().Set(Gf.Vec3d(*c.pos))
    g.CreateDisplayColorAttr([_vec3f(link.color)])
    prim = g.GetPrim()
    UsdPhysics.CollisionAPI.Apply(prim)
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material, UsdShade.Tokens.weakerThanDescendants, "physics")
    m = MATERIALS[link.material]
    if m.priority:
        prim.CreateAttribute("mjc:priority", Sdf.ValueTypeNames.Int, custom=True).Set(m.priority)
    if m.solref:
        prim.CreateAttribute("mjc:solref", Sdf.ValueTypeNames.Float2, custom=True).Set(Gf.Vec2f(*m.solref))
    if m.solimp:
        prim.CreateAttribute("mjc:solimp", Sdf.ValueTypeNames.FloatArray, custom=True).Set(list(m.solimp))


def _define_link(stage: Usd.Stage, link: Link, pos, materials) -> Usd.Prim:
    x = UsdGeom.Xform.Define(stage, f"{ROBOT_PRIM}/{link.name}")
    x.AddTranslateOp().Set(Gf.Vec3d(*pos))
    prim = x.GetPrim()
    UsdPhysics.RigidBodyAPI.Apply(prim)
    mass = UsdPhysics.MassAPI.Apply(prim)
    mass.CreateMassAttr(link.mass)
    mass.CreateCenterOfMassAttr(_vec3f(link.com))
    mass.CreateDiagonalInertiaAttr(_vec3f(link.inertia))
    mass.CreatePrincipalAxesAttr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
    for i, c in enumerate(link.colliders):
        name = "collision" if len(link.colliders) == 1 else f"collision_{i}"
        _define_collider(stage, f"{prim.GetPath()}/{name}", c, link, materials[link.material])
    return prim


def _define_joint(stage: Usd.Stage, j: Joint, *, locked: bool = False) -> None:
    path = f"{ROBOT_PRIM}/joints/{j.name}"
    if j.actuated and not locked:
        joint = UsdPhysics.RevoluteJoint.Define(stage, path)
        joint.CreateAxisAttr(j.axis)
        joint.CreateLowerLimitAttr(j.lower * DEG)  # USD angles are in degrees
        joint.CreateUpperLimitAttr(j.upper * DEG)
        drive = UsdPhysics.DriveAPI.Apply(joint.GetPrim(), "angular")
        drive.CreateTypeAttr("force")
        drive.CreateStiffnessAttr(j.kp / DEG)  # USD angular drive gains are per degree
        drive.CreateDampingAttr(j.kd / DEG)
        drive.CreateMaxForceAttr(j.motor.peak_torque)
        drive.CreateTargetPositionAttr(j.default * DEG)
        prim = joint.GetPrim()
        prim.CreateAttribute("newton:armature", Sdf.ValueTypeNames.Float, custom=True).Set(j.motor.armature)
        prim.CreateAttribute("newton:velocityLimit", Sdf.ValueTypeNames.Float, custom=True).Set(
            j.motor.no_load_speed * DEG
        )
    else:
        joint = UsdPhysics.FixedJoint.Define(stage, path)
    joint.CreateBody0Rel().SetTargets([Sdf.Path(f"{ROBOT_PRIM}/{j.parent}")])
    joint.CreateBody1Rel().SetTargets([Sdf.Path(f"{ROBOT_PRIM}/{j.child}")])
    joint.CreateLocalPos0Attr(_vec3f(j.origin))
    joint.CreateLocalRot0Attr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
    joint.CreateLocalPos1Attr(Gf.Vec3f(0.0, 0.0, 0.0))
    joint.CreateLocalRot1Attr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))


def author_robot(spec: RobotSpec = SPEC) -> Usd.Stage:
    """Build the robot stage in memory."""
    stage = Usd.Stage.CreateInMemory()
    layer = stage.GetRootLayer()
    layer.documentation = (
        "KLEIYN quadruped with an active pitch waist. Generated by `python -m kleiyn_newton.assets` from "
        "kleiyn_newton/robot.py; do not edit by hand."
    )
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, ROBOT_PRIM).GetPrim()
    stage.SetDefaultPrim(root)
    UsdPhysics.ArticulationRootAPI.Apply(root)
    # Links of one robot never collide with each other (the legs fold close to the body and the waist halves meet).
    root.CreateAttribute("newton:selfCollisionEnabled", Sdf.ValueTypeNames.Bool, custom=True).Set(False)
    materials = _define_materials(stage)
    positions = link_positions(spec)
    for link in spec.links:
        _define_link(stage, link, positions[link.name], materials)
    UsdGeom.Scope.Define(stage, f"{ROBOT_PRIM}/joints")
    for j in spec.joints:
        if j.name != WAIST_JOINT:
            _define_joint(stage, j)
    waist = spec.joint(WAIST_JOINT)
    vset = root.GetVariantSets().AddVariantSet(WAIST_VARIANT_SET)
    for variant in WAIST_VARIANTS:
        vset.AddVariant(variant)
        vset.SetVariantSelection(variant)
        with vset.GetVariantEditContext():
            _define_joint(stage, waist, locked=(variant == "locked"))
    vset.SetVariantSelection(WAIST_VARIANTS[0])
    return stage


def robot_usd_text(spec: RobotSpec = SPEC) -> str:
    stage = author_robot(spec)  # keep the stage alive: its root layer is only weakly held
    return stage.GetRootLayer().ExportToString()


def write_robot_usd(path: Path, spec: RobotSpec = SPEC) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(robot_usd_text(spec))
    return path
