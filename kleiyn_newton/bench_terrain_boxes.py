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
