"""TEMPORARY (issue 3 measurement only): the CGCL grid as static boxes (convex pieces along the arc and wall)
for MuJoCo's own collision, to compare against the triangle meshes + Newton's CollisionPipeline. Boxes cannot
carry the roughness displacement, so the cells are smooth. Removed once the comparison is in docs/terrain.md."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pxr import Gf, UsdGeom, UsdPhysics

from kleiyn_newton import terrain as T
from kleiyn_newton.assets.terrain import author_terrain

ARC_BOXES = 8


def write_box_grid(path: Path, cfg: T.ClimbGridConfig = T.ClimbGridConfig()) -> Path:
    grid = T.chimney_grid(cfg)
    meshes, grid.meshes = grid.meshes, []
    stage = author_terrain(grid)
    n = 0
    for c in range(grid.num_cells):
        cell = cfg.cell(int(grid.level[c]), int(grid.column[c]))
        cx, cy = grid.origins[c, :2]
        w2, r, rv, h = cell.width / 2, cell.radius, cell.arc_height, cell.height
        phi = np.linspace(math.pi / 2, 0.0, ARC_BOXES + 1)
        pts = np.stack([-w2 + r - r * np.cos(phi), rv - rv * np.sin(phi)], axis=1)
        pts = np.vstack([pts, [[-w2, h]]])
        for side in (-1, 1):
            for a, b in zip(pts[:-1], pts[1:]):
                seg = b - a
                length = float(np.linalg.norm(seg))
                if length < 1e-6:
                    continue
                e = seg / length
                nrm = np.array([e[1], -e[0]])  # outward (into the gap) for the left wall
                t = T.WALL_THICKNESS
                mid = (a + b) / 2 - nrm * t / 2
                theta = math.degrees(math.atan2(-e[1], e[0]))
                x, ang = (mid[0], theta) if side < 0 else (-mid[0], -theta)
                cube = UsdGeom.Cube.Define(stage, f"/terrain/meshes/box_{n}")
                n += 1
                cube.CreateSizeAttr(1.0)
                xf = UsdGeom.Xformable(cube)
                xf.AddTranslateOp().Set(Gf.Vec3d(cx + x, cy, mid[1]))
                xf.AddRotateYOp().Set(ang)
                xf.AddScaleOp().Set(Gf.Vec3f(length + 0.01, cell.length, t))
                UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    stage.GetRootLayer().Export(str(path))
    return path


def contact_quality(rep: str) -> dict:
    """Foot-sphere probes on the CPU for one representation ("mesh": Newton's pipeline, "boxes": MuJoCo's own):
    200 N sideways into a wall (zero gravity), dropped on the arc, 200 N down into a sharp corner."""
    import warp as wp  # noqa: PLC0415

    import newton  # noqa: PLC0415
    from kleiyn_newton.assets.terrain import write_terrain_usd  # noqa: PLC0415
    from kleiyn_newton.robot import FOOT_RADIUS as R, TOTAL_MASS  # noqa: PLC0415
    from kleiyn_newton.world import SimConfig, solver_kwargs  # noqa: PLC0415
    from dataclasses import replace  # noqa: PLC0415

    cells = [T.ChimneyCell(width=0.9, radius=0.3, length=2.0), T.ChimneyCell(width=0.9, radius=0.0, length=2.0)]
    cfg = T.ClimbGridConfig(levels=2, widths=(0.9,), length=2.0, roughness_max=0.0, spacing=(3.0, 3.0))
    if rep == "mesh":
        grid = T.chimney_grid(cfg)
        path = write_terrain_usd(grid, Path("/tmp/kleiyn_probe_mesh.usdc"))
    else:
        grid = T.chimney_grid(cfg)
        path = write_box_grid(Path("/tmp/kleiyn_probe_boxes.usda"), cfg)
    c0, c1 = grid.origins[0, :2], grid.origins[1, :2]  # level 0 (r = 0.3), level 1 (r = 0)
    starts = [(c0[0] - 0.45 + R + 1e-3, c0[1], 2.0), (c0[0] - 0.45 + 0.05, c0[1], 1.2), (c1[0] - 0.45 + R + 1e-3, c1[1], R + 1e-3)]
    pushes = [(-200.0, 0.0, 0.0), (0.0, 0.0, 0.0), (-141.4, 0.0, -141.4)]
    scene = newton.ModelBuilder(up_axis=newton.Axis.Z)
    newton.solvers.SolverMuJoCo.register_custom_attributes(scene)
    for k, p in enumerate(starts):
        b = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0 if k == 0 else -9.81))
        body = b.add_body(xform=wp.transform(wp.vec3(*p), wp.quat_identity()), mass=TOTAL_MASS / 4,
                          inertia=wp.mat33(np.eye(3) * 0.4 * TOTAL_MASS / 4 * R * R))
        b.add_shape_sphere(body, radius=R, cfg=newton.ModelBuilder.ShapeConfig(mu=0.8, density=0.0))
        scene.add_world(b)
    scene.add_usd(str(path))
    scene.add_ground_plane()
    model = scene.finalize(device="cpu")
    sim = replace(SimConfig(), use_mujoco_contacts=(rep == "boxes"))
    solver = newton.solvers.SolverMuJoCo(model, **solver_kwargs(sim))
    pipe = None if rep == "boxes" else newton.CollisionPipeline(model)
    contacts = None if pipe is None else pipe.contacts()
    s0, s1, ctrl = model.state(), model.state(), model.control()
    force = wp.array([wp.spatial_vector(*f, 0.0, 0.0, 0.0) for f in pushes], dtype=wp.spatial_vector, device="cpu")
    traj = []
    for _ in range(300):
        s0.clear_forces()
        wp.copy(s0.body_f, force)
        if pipe is not None:
            pipe.collide(s0, contacts)
        solver.step(s0, s1, ctrl, contacts, sim.dt)
        s0, s1 = s1, s0
        traj.append(s0.body_q.numpy()[:, :3].copy())
    traj = np.array(traj)
    wall_gap = traj[:, 0, 0] - (c0[0] - 0.45) - R
    arc = traj[:, 1]
    floor = cells[0].floor_height(arc[:, 0] - c0[0])
    corner = traj[:, 2]
    return {
        "wall_press_max_penetration_mm": float(-wall_gap.min() * 1e3),
        "arc_drop_final_height_mm": float((arc[-1, 2] - R) * 1e3),
        "arc_drop_max_penetration_mm": float(-(arc[:, 2] - floor - R).min() * 1e3),
        "corner_max_penetration_x_mm": float(-(corner[:, 0] - (c1[0] - 0.45) - R).min() * 1e3),
        "corner_max_penetration_z_mm": float(-(corner[:, 2] - R).min() * 1e3),
    }


if __name__ == "__main__":
    for rep in ("mesh", "boxes"):
        print(rep, {k: round(v, 2) for k, v in contact_quality(rep).items()})
