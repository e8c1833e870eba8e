"""Terrains: chimney geometry against the analytic ellipse and gap, roughness bounds, seeding, committed USD, and
collisions in Newton with the robot's foot sphere (Newton's collision pipeline on the CPU device)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import warp as wp

import newton
from kleiyn_newton import robot
from kleiyn_newton import terrain as T
from kleiyn_newton.assets.__main__ import TERRAINS, generated_assets
from kleiyn_newton.assets.terrain import read_cell_table, write_terrain_usd
from kleiyn_newton.paths import USD_DIR
from kleiyn_newton.world import SimConfig, solver_kwargs

R = robot.FOOT_RADIUS


def _sample_triangles(mesh, faces, n, seed=0):
    """Uniform random points on the given faces (barycentric), as an independent surface sample."""
    rng = np.random.default_rng(seed)
    tri = mesh.vertices[mesh.faces[faces]]
    pick = rng.integers(0, len(faces), n)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])


def _inner_faces(mesh, w, pred):
    """Faces of a left wall whose three vertices satisfy ``pred(x, z)`` and lie on its gap side."""
    v = mesh.vertices[mesh.faces]
    ok = pred(v[..., 0], v[..., 2]) & (v[..., 0] > -w / 2 - 0.05)
    return np.flatnonzero(ok.all(axis=1))


@pytest.mark.parametrize("radius", [0.30, 0.15])
def test_arc_points_lie_on_the_ellipse(radius):
    cell = T.ChimneyCell(width=0.9, radius=radius)
    left = T.chimney_wall(cell, -1)
    w, rv = cell.width, cell.arc_height
    faces = _inner_faces(left, w, lambda x, z: z <= rv + 1e-9)
    assert len(faces) > 0
    p = _sample_triangles(left, faces, 20000)
    cx, cz = -w / 2 + radius, rv
    f = ((p[:, 0] - cx) / radius) ** 2 + ((p[:, 2] - cz) / rv) ** 2 - 1.0
    grad = np.hypot(2 * (p[:, 0] - cx) / radius**2, 2 * (p[:, 2] - cz) / rv**2)
    distance = np.abs(f) / grad  # first-order distance to the ellipse
    assert distance.max() < 1e-3
    # The arc spans the whole junction: from the floor at x = -w/2 + r up to the wall at z = rv.
    assert p[:, 2].min() < 0.01 and p[:, 2].max() > rv - 0.01
    assert p[:, 0].max() == pytest.approx(cx, abs=2e-3) and p[:, 0].min() == pytest.approx(-w / 2, abs=1e-3)


def _ellipse(cell, n=20001):
    """The left wall's junction ellipse, densely sampled from the floor end to the wall end."""
    t = np.linspace(np.pi / 2, 0.0, n)
    w2, r, rv = cell.width / 2, cell.radius, cell.arc_height
    return np.stack([-w2 + r - r * np.cos(t), rv - rv * np.sin(t)], axis=1)


def _slab_faces(block):
    """The gap-side faces (start, end, unit normal into the gap) of a wall's slab rows, in the (x, z) plane."""
    faces = []
    for x, y, z, pitch, hx, hy, hz in block:
        ex, ez = np.array([np.cos(pitch), -np.sin(pitch)]), np.array([np.sin(pitch), np.cos(pitch)])  # R_y axes
        centre = np.array([x, z]) - hz * ez  # of the face on the gap side
        faces.append((centre - hx * ex, centre + hx * ex, -ez))
    return faces


@pytest.mark.parametrize("radius, k", [(0.30, T.BOX_ARC_SEGMENTS), (0.12, T.BOX_ARC_SEGMENTS),
                                       (0.0, T.BOX_ARC_SEGMENTS), (0.30, 12)])
def test_cell_boxes_face_the_gap_along_tangents_of_the_arc(radius, k):
    """The box form of a cell: each wall's face box spans the wall from where the arc's slabs end up to its top, and
    the k slabs' gap-side faces lie on tangents of the junction ellipse (each touches it, none cuts into the gap),
    joined end to end from the floor to the wall plane (no holes)."""
    cell = T.ChimneyCell(width=0.9, radius=radius, length=3.0)
    rows = T.cell_boxes(cell, segments=k)
    w2, rv = cell.width / 2, cell.arc_height
    assert rows.shape == (2 * (1 + k), len(T.BOX_FIELDS))
    for side, block in ((-1.0, rows[: 1 + k]), (1.0, rows[1 + k :])):
        x, y, z, pitch, hx, hy, hz = block[0]
        assert pitch == 0.0 and x - side * hx == pytest.approx(side * w2)  # inner face on the wall plane
        assert (z + hz, hy) == pytest.approx((cell.height, cell.length / 2))
        faces = _slab_faces(block[1:])
        for a, b, inward in faces:
            assert inward[1] >= -1e-9 and side * inward[0] <= 1e-9  # faces up and towards the gap's centre
        for row, pose in zip(block, T.box_poses(block)):  # Newton's transform of a row: R_y(pitch) as Warp builds it
            q = wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), float(row[3]))
            assert pose == pytest.approx([*row[:3], q[0], q[1], q[2], q[3]], abs=1e-6)  # Warp: float32
        assert np.allclose(block[1:, 5], cell.length / 2)
        if radius > 0:
            ellipse = _ellipse(cell) * np.array([-side, 1.0])
            for a, _, inward in faces:
                ahead = (ellipse - a) @ inward  # the ellipse's distance in front of the face's line, on the gap side
                assert ahead.min() == pytest.approx(0.0, abs=1e-6)  # it touches the line and lies wholly in front
        else:
            assert np.allclose([p[0] for f in faces for p in f[:2]], side * w2)  # the wall's lowest metre
        # Ordered from the floor to the wall, each face starting where the last one ended, the last where the face
        # box begins.
        chain = sorted([sorted(f[:2], key=lambda p: p[1]) for f in faces], key=lambda e: e[0][1])
        assert chain[0][0][1] == pytest.approx(0.0, abs=1e-9)
        assert side * chain[0][0][0] >= w2 - radius - 1e-9  # the floor runs on under the first slab
        assert chain[-1][1] == pytest.approx([side * w2, z - hz], abs=1e-9)
        assert z - hz <= rv + 1e-9
        for (_, end), (start, _) in zip(chain[:-1], chain[1:]):
            assert start == pytest.approx(end, abs=1e-9)


@pytest.mark.parametrize("k, gap, kink", [(4, 11.5e-3, 19.0), (6, 5.5e-3, 11.0), (12, 1.5e-3, 4.0)])
def test_cell_box_arc_stays_near_the_ellipse_and_meets_the_floor_gently(k, gap, kink):
    """How far the slabs' faces widen the gap beyond the r = 0.3 m ellipse (each face point's distance from the
    densely sampled ellipse, worst over the faces), and the slope of the lowest face, where a rolling foot comes down
    onto the floor (degrees)."""
    cell = T.ChimneyCell(width=0.9, radius=0.3, length=3.0)
    ellipse = _ellipse(cell)
    worst, slopes = 0.0, []
    for a, b, _ in _slab_faces(T.cell_boxes(cell, segments=k)[1 : 1 + k]):  # the left wall's slabs
        pts = a + np.linspace(0.0, 1.0, 400)[:, None] * (b - a)
        worst = max(worst, np.hypot(*(pts[:, None] - ellipse[None]).transpose(2, 0, 1)).min(axis=1).max())
        slopes.append(np.degrees(np.arctan2(abs(b[1] - a[1]), abs(b[0] - a[0]))))
    assert worst < gap
    assert min(slopes) < kink  # the lowest face, the flattest


def test_cell_box_tiles_carry_the_bounded_seeded_roughness():
    """With tiles, each wall's face above the arc's slabs is a grid of boxes that covers it exactly (no gap, no
    overlap along the wall), each standing out by at most the roughness; none at roughness 0; the same seed, the same
    tiles."""
    ny, nz, k = 7, 6, T.BOX_ARC_SEGMENTS
    rough = T.ChimneyCell(width=1.0, radius=0.1, roughness=0.03, length=3.5, seed=4)
    smooth = replace(rough, roughness=0.0)
    for cell in (rough, smooth):
        rows = T.cell_boxes(cell, tiles=(ny, nz))
        assert rows.shape == (2 * (ny * nz + k), 7)
        for side, block in ((-1.0, rows[: ny * nz]), (1.0, rows[ny * nz + k : 2 * ny * nz + k])):
            x, y, z, pitch, hx, hy, hz = block.T
            assert np.all(pitch == 0.0)
            stand_out = side * (side * cell.width / 2 - (x - side * hx))  # inner face's offset into the gap
            assert np.abs(stand_out).max() <= cell.roughness + 1e-12
            # The tiles' (y, z) rectangles cover [-L/2, L/2] x [z0, h] exactly, z0 where the slabs end: areas add
            # up, no two overlap.
            z0 = T.arc_slab_faces(cell, k)[-1, 1]
            assert np.sum(4 * hy * hz) == pytest.approx(cell.length * (cell.height - z0))
            lo, hi = np.stack([y - hy, z - hz], 1), np.stack([y + hy, z + hz], 1)
            assert lo.min(0) == pytest.approx([-cell.length / 2, z0])
            assert hi.max(0) == pytest.approx([cell.length / 2, cell.height])
            inter = np.clip(np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None]), 0, None).prod(-1)
            assert np.allclose(inter - np.diag(np.diag(inter)), 0.0)
            if cell.roughness == 0.0:
                assert np.allclose(stand_out, 0.0)
            else:
                assert np.ptp(stand_out) > cell.roughness / 3  # a rough wall, not a shifted one
    assert np.array_equal(T.cell_boxes(rough, tiles=(ny, nz)), T.cell_boxes(replace(rough), tiles=(ny, nz)))
    other_seed = T.cell_boxes(replace(rough, seed=5), tiles=(ny, nz))
    assert not np.array_equal(T.cell_boxes(rough, tiles=(ny, nz)), other_seed)


@pytest.mark.parametrize("width", [0.75, 0.9, 1.1])
def test_gap_and_height(width):
    cell = T.ChimneyCell(width=width, radius=0.2)
    left, right = T.chimney_walls(cell)
    xl = _sample_triangles(left, _inner_faces(left, width, lambda x, z: z >= cell.arc_height - 1e-9), 2000)
    mirrored = right.copy()
    mirrored.vertices[:, 0] *= -1  # the right wall is the left one mirrored
    xr = _sample_triangles(right, _inner_faces(mirrored, width, lambda x, z: z >= cell.arc_height - 1e-9), 2000)
    assert xr[:, 0].min() - xl[:, 0].max() == pytest.approx(width, abs=1e-3)
    assert xr[:, 0].max() - xl[:, 0].min() == pytest.approx(width, abs=1e-3)
    for wall in (left, right):
        assert wall.bounds[1, 2] == pytest.approx(4.0, abs=1e-9)
        assert wall.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
        # A closed solid with outward faces (Newton's mesh collision is one-sided).
        assert wall.is_watertight and wall.is_winding_consistent and wall.volume > 0
        assert wall.bounds[1, 1] - wall.bounds[0, 1] == pytest.approx(cell.length)


def test_sharp_corner_and_floor_profile():
    cell = T.ChimneyCell(width=0.9, radius=0.0)
    left = T.chimney_wall(cell, -1)
    inner = left.vertices[left.vertices[:, 0] > -0.45 - 1e-9]
    np.testing.assert_allclose(inner[:, 0], -0.45, atol=1e-12)  # vertical down to the floor
    assert inner[:, 2].min() == 0.0
    smooth = T.ChimneyCell(width=1.0, radius=0.3)
    d = np.array([0.0, 0.1, 0.3, 0.5])  # distance from the left wall
    z_ref = smooth.arc_height * (1 - np.sqrt(1 - np.clip((0.3 - d) / 0.3, 0, 1) ** 2))
    np.testing.assert_allclose(smooth.floor_height(-0.5 + d), z_ref)


def test_roughness_is_bounded_seeded_and_zero_at_level_zero():
    cfg = T.ClimbGridConfig()
    assert cfg.cell(0, 2).roughness == 0.0 and cfg.cell(0, 2).radius == pytest.approx(0.30)
    last = cfg.cell(cfg.levels - 1, 2)
    assert last.radius == pytest.approx(0.0) and last.roughness == pytest.approx(cfg.roughness_max)
    smooth = T.chimney_wall(replace(last, roughness=0.0), -1)
    rough = T.chimney_wall(last, -1)
    wall_face = lambda m: m.vertices[(m.vertices[:, 0] > -0.5 - 0.1) & (m.vertices[:, 2] > 0.2)]  # noqa: E731
    x = wall_face(rough)[:, 0] + last.width / 2  # displacement from the smooth face
    assert np.abs(x).max() <= last.roughness + 1e-9
    assert np.abs(x).max() > 0.5 * last.roughness  # it is actually rough
    assert np.allclose(wall_face(smooth)[:, 0], -last.width / 2)
    level0 = T.chimney_wall(cfg.cell(0, 2), -1)
    np.testing.assert_array_equal(level0.vertices, T.chimney_wall(replace(cfg.cell(0, 2), seed=99), -1).vertices)
    np.testing.assert_array_equal(rough.vertices, T.chimney_wall(last, -1).vertices)  # same seed, same terrain
    assert not np.array_equal(rough.vertices, T.chimney_wall(replace(last, seed=last.seed + 1), -1).vertices)


def test_wall_seeds_repeat_the_widths_with_walls_of_their_own(tmp_path, monkeypatch):
    """ClimbGridConfig.wall_seeds: every width once per repeat, the first repeat the single grid's cells; the other
    repeats have the same width, radius and roughness amplitude but another pattern; env.wall_seeds builds it."""
    small = dict(levels=2, widths=(0.9, 1.1), length=2.0)
    single, twice = T.chimney_grid(T.ClimbGridConfig(**small)), T.chimney_grid(T.ClimbGridConfig(**small, wall_seeds=2))
    assert (twice.num_levels, twice.num_columns) == (2, 4)
    row = lambda g, key: g.params[key].reshape(2, -1)  # noqa: E731
    np.testing.assert_allclose(row(twice, "width"), [[0.9, 1.1, 0.9, 1.1]] * 2)
    for key in ("seed", "roughness", "radius", "width"):
        np.testing.assert_array_equal(row(twice, key)[:, :2], row(single, key))
        if key != "seed":
            np.testing.assert_array_equal(row(twice, key)[:, 2:], row(single, key))
    assert len(set(twice.params["seed"])) == twice.num_cells
    cfg = T.ClimbGridConfig(**small, wall_seeds=2)
    first, other = T.chimney_wall(cfg.cell(1, 0), -1), T.chimney_wall(cfg.cell(1, 2), -1)
    assert first.vertices.shape == other.vertices.shape and not np.allclose(first.vertices, other.vertices)
    with pytest.raises(ValueError, match="wall_seeds"):
        T.chimney_grid(T.ClimbGridConfig(**small, wall_seeds=0))
    from kleiyn_newton import env as E
    from kleiyn_newton.assets.terrain import read_cell_table
    from kleiyn_newton.tasks import make_config

    monkeypatch.setattr(E, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(E, "ClimbGridConfig", lambda **kw: T.ClimbGridConfig(**small, **kw))  # a small grid, fast
    t = read_cell_table(E.resolve_terrain(make_config("climb", wall_seeds=2)))
    assert t.num_columns == 4 and list(t.params["seed"]) == list(twice.params["seed"])
    assert [f.name for f in tmp_path.iterdir()] == ["terrain_climb_grid_seeds2.usdc"]  # no part file left behind
    with pytest.raises(ValueError, match="shape the climb_grid"):
        E.resolve_terrain(make_config("walk", wall_seeds=2))


def test_wall_widths_build_the_climb_grid_with_other_chimneys(tmp_path, monkeypatch):
    """env.wall_widths: the grid's columns are those widths (with wall_seeds: each repeated), in a cache file of
    their own; widths outside the chimneys' range are refused."""
    from kleiyn_newton import env as E
    from kleiyn_newton.assets.terrain import read_cell_table
    from kleiyn_newton.tasks import make_config

    monkeypatch.setattr(E, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(E, "ClimbGridConfig", lambda **kw: T.ClimbGridConfig(levels=2, length=2.0, **kw))
    t = read_cell_table(E.resolve_terrain(make_config("climb", wall_widths=(0.8, 0.85, 1.1), wall_seeds=2)))
    assert (t.num_levels, t.num_columns) == (2, 6)
    np.testing.assert_allclose(t.params["width"].reshape(2, -1), [[0.8, 0.85, 1.1] * 2] * 2)
    assert [f.name for f in tmp_path.iterdir()] == ["terrain_climb_grid_w0.800-0.850-1.100_seeds2.usdc"]
    for bad in ((), (0.5, 0.9)):
        with pytest.raises(ValueError, match="wall_widths"):
            E.resolve_terrain(make_config("climb", wall_widths=bad))


def test_curriculum_grid_levels_and_columns():
    cfg = T.ClimbGridConfig()
    grid = T.chimney_grid(cfg)
    assert grid.num_cells == cfg.levels * len(cfg.widths) and len(grid.meshes) == 2 * grid.num_cells
    r = grid.params["radius"].reshape(cfg.levels, -1)
    rough = grid.params["roughness"].reshape(cfg.levels, -1)
    assert np.all(np.diff(r[:, 0]) < 0) and np.all(np.diff(rough[:, 0]) > 0)  # harder with every level
    np.testing.assert_allclose(grid.params["width"].reshape(cfg.levels, -1)[0], cfg.widths)
    assert grid.cell(3, 4) == 3 * len(cfg.widths) + 4
    # Cells never overlap: every wall of one cell is clear of every other cell's walls.
    boxes = np.array([m.bounds for _, m in grid.meshes])
    for i in range(len(boxes)):
        others = np.delete(boxes, i, axis=0)
        overlap = np.all(others[:, 0, :2] < boxes[i, 1, :2], axis=1) & np.all(others[:, 1, :2] > boxes[i, 0, :2], axis=1)
        assert not overlap.any()


def test_walking_grid_steps():
    cfg = T.WalkGridConfig()
    grid = T.walk_grid(cfg)
    assert grid.column_names == T.WALK_COLUMNS
    top = cfg.levels - 1
    assert cfg.step_height(top) >= 0.15  # the paper's outdoor test: ~150 mm steps
    for kind in ("stairs_up", "stairs_down"):
        mesh = dict(grid.meshes)[f"L{top:02d}_C{T.WALK_COLUMNS.index(kind):02d}_{kind}"]
        levels = np.unique(np.round(mesh.vertices[:, 2], 9))
        np.testing.assert_allclose(np.diff(levels), cfg.step_height(top), atol=1e-9)  # uniform risers
    rough = dict(grid.meshes)[f"L{top:02d}_C01_rough"]
    tops = rough.vertices[rough.vertices[:, 2] > -5e-4]  # the surface, not the closing base below it
    assert tops[:, 2].min() >= 0.0 and tops[:, 2].max() <= cfg.rough_amplitude(top) + 1e-9
    assert tops[:, 2].max() > 0.5 * cfg.rough_amplitude(top)


@pytest.mark.parametrize("kind", ["stairs_up", "stairs_down"])
def test_walking_evaluation_stairs(kind):
    """One cell of stairs for play.py: uniform risers, as many rings of treads as fit between the plateau and the
    edge, and the robot's start in the pit (up) or on the plateau (down)."""
    from kleiyn_newton.robot import STANDING_HEIGHT

    step, size, cfg = 0.12, 9.0, T.WalkGridConfig()
    grid = T.walk_eval_grid(kind, step, size)
    assert grid.num_cells == 1 and grid.column_names == (kind,)
    rings = math.floor((size / 2 - cfg.plateau / 2) / cfg.step_width)  # 10 treads of 0.35 m outside the 1.6 m plateau
    (_, mesh), = grid.meshes
    heights = np.unique(np.round(mesh.vertices[:, 2], 9))
    np.testing.assert_allclose(np.diff(heights), step, atol=1e-9)
    top = (rings if kind == "stairs_up" else rings + 1) * step  # down: the outermost tread is a riser above the ground
    assert heights.max() == pytest.approx(top)
    np.testing.assert_allclose(mesh.bounds[:, :2], [[-size / 2] * 2, [size / 2] * 2], atol=1e-9)
    start = 0.0 if kind == "stairs_up" else top
    np.testing.assert_allclose(grid.origins[0], [0.0, 0.0, STANDING_HEIGHT + start], atol=1e-9)
    with pytest.raises(ValueError, match="stairs"):
        T.walk_eval_grid("flat", step)


def test_committed_terrain_usd_equals_generator_output():
    for name, content in generated_assets(list(TERRAINS)).items():
        assert (USD_DIR / name).read_bytes() == content, f"{name} is stale: run `python -m kleiyn_newton.assets`"


def test_cell_table_round_trips_through_usd(tmp_path):
    grid = T.chimney_row([T.ChimneyCell(width=0.8), T.ChimneyCell(width=1.05, radius=0.1)], "two")
    table = read_cell_table(write_terrain_usd(grid, tmp_path / "two.usdc"))
    np.testing.assert_allclose(table.origins, grid.origins)
    np.testing.assert_array_equal(table.level, grid.level)
    np.testing.assert_allclose(table.params["width"], [0.8, 1.05])


# ---------------------------------------------------------------------------------------------------------------------
# Collision in Newton: free spheres of the robot's foot radius against the terrain meshes
# ---------------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=["meshes", "boxes"])
def sphere_probe(request, tmp_path_factory):
    """A U cell (r = 0.3) and a sharp cell (r = 0) 3 m apart; zero gravity for the wall press (world 0), gravity
    for the drop onto the arc (world 1) and the corner push (world 2). Each sphere carries a quarter of the
    robot's mass, its share when bracing. "meshes": the cells' USD meshes with Newton's collision pipeline;
    "boxes": the cells as boxes (terrain.cell_boxes) with MuJoCo's own collision. The project's contact gap either
    way. Returns per-step sphere positions (steps, 3, 3) and the cell centres."""
    cells = [T.ChimneyCell(width=0.9, radius=0.3, length=2.0), T.ChimneyCell(width=0.9, radius=0.0, length=2.0)]
    grid = T.chimney_row(cells, "probe", spacing=3.0)
    cx = grid.origins[:, 0]
    starts = [(cx[0] - 0.45 + R + 1e-3, 0.0, 2.0), (cx[0] - 0.45 + 0.05, 0.0, 1.2),
              (cx[1] - 0.45 + R + 1e-3, 0.0, R + 1e-3)]
    pushes = [(-200.0, 0.0, 0.0), (0.0, 0.0, 0.0), (-141.4, 0.0, -141.4)]  # 200 N into the wall / the corner
    scene = newton.ModelBuilder(up_axis=newton.Axis.Z)
    newton.solvers.SolverMuJoCo.register_custom_attributes(scene)
    for k, p in enumerate(starts):
        b = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0 if k == 0 else -9.81))
        body = b.add_body(xform=wp.transform(wp.vec3(*p), wp.quat_identity()), mass=robot.TOTAL_MASS / 4,
                          inertia=wp.mat33(np.eye(3) * 0.4 * robot.TOTAL_MASS / 4 * R * R))
        b.add_shape_sphere(body, radius=R, cfg=newton.ModelBuilder.ShapeConfig(mu=0.8, density=0.0))
        scene.add_world(b)
    boxes = request.param == "boxes"
    if boxes:
        wall = newton.ModelBuilder.ShapeConfig(mu=0.8)
        for cell, c in zip(cells, cx):
            rows = T.cell_boxes(cell, centre=(c, 0.0))
            for (hx, hy, hz), pose in zip(rows[:, 4:], T.box_poses(rows)):
                scene.add_shape_box(-1, xform=wp.transform(pose[:3], pose[3:]), hx=hx, hy=hy, hz=hz, cfg=wall)
    else:
        scene.add_usd(str(write_terrain_usd(grid, tmp_path_factory.mktemp("terrain") / "probe.usdc")))
    scene.add_ground_plane()
    sim = replace(SimConfig(), use_mujoco_contacts=boxes)
    scene.shape_gap = [sim.contact_gap] * len(scene.shape_gap)  # as World sets it
    model = scene.finalize(device="cpu")
    solver = newton.solvers.SolverMuJoCo(model, **solver_kwargs(sim))
    pipe = None if boxes else newton.CollisionPipeline(model)
    contacts = None if boxes else pipe.contacts()
    s0, s1, ctrl = model.state(), model.state(), model.control()
    force = wp.array([wp.spatial_vector(*f, 0.0, 0.0, 0.0) for f in pushes], dtype=wp.spatial_vector, device="cpu")
    traj = []
    for _ in range(300):  # 1.5 s
        s0.clear_forces()
        wp.copy(s0.body_f, force)
        if pipe is not None:
            pipe.collide(s0, contacts)
        solver.step(s0, s1, ctrl, contacts, sim.dt)
        s0, s1 = s1, s0
        traj.append(s0.body_q.numpy()[:, :3].copy())
    return np.array(traj), cx


def test_sphere_pressed_into_a_wall_stops_at_its_surface(sphere_probe):
    traj, cx = sphere_probe
    gap = traj[:, 0, 0] - (cx[0] - 0.45) - R  # > 0: clear of the wall surface
    assert gap.min() > -5e-3  # never more than 5 mm in, never through
    assert np.abs(gap[-50:]).max() < 5e-3  # and it rests on the surface, pressed against it


def test_sphere_dropped_on_the_arc_rolls_to_the_floor(sphere_probe, request):
    traj, cx = sphere_probe
    p = traj[:, 1]
    assert p[-1, 2] == pytest.approx(R, abs=3e-3)  # on the floor
    assert abs(p[-1, 0] - cx[0]) < 0.45 - R  # between the walls
    cell = T.ChimneyCell(width=0.9, radius=0.3)
    boxes = request.node.callspec.params["sphere_probe"] == "boxes"
    if boxes:  # the slabs' faces (tangents of the ellipse, up to 11 mm outside it), the floor between them
        faces = T.arc_slab_faces(cell)[::-1]  # x increasing from the wall to the floor
        floor = np.interp(-np.abs(p[:, 0] - cx[0]), faces[:, 0], faces[:, 1])
    else:
        floor = cell.floor_height(p[:, 0] - cx[0])
    # Never sank into the arc on the way down. The boxes' 4 slabs (terrain.BOX_ARC_SEGMENTS) bring the sphere down
    # onto the floor at about 2.7 m/s with a kink, and MuJoCo's soft contact lets it briefly 7.0 mm into them (6
    # chords, before the tangents: 7.9 mm; 12: 3.3 mm); docs/terrain.md weighs that against the boxes' speed.
    sink = 10e-3 if boxes else 5e-3
    assert np.all(p[:, 2] - floor > R - sink)


def test_sphere_pushed_into_a_sharp_corner_stays_out_of_both_faces(sphere_probe):
    traj, cx = sphere_probe
    p = traj[:, 2]
    assert (p[:, 0] - (cx[1] - 0.45) - R).min() > -5e-3
    assert (p[:, 2] - R).min() > -5e-3


# ---------------------------------------------------------------------------------------------------------------------
# Cell origins: the robot at every cell of the committed terrains
# ---------------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=["climb_grid", "climb_eval", "walk_grid", "climb_boxes"])
def robots_at_origins(request):
    """One world per cell of a committed terrain, each robot at its cell's origin, PD-held for 1.5 s. "climb_boxes":
    the CGCL grid's cells as per-world boxes (terrain.cell_boxes), each world holding only its own cell."""
    from kleiyn_newton import paths
    from kleiyn_newton.world import World

    path = paths.TERRAINS
    boxes = request.param == "climb_boxes"
    table = read_cell_table(path["climb_grid" if boxes else request.param])
    per_world = None
    if boxes:
        per_world = np.stack([
            T.cell_boxes(T.ChimneyCell(width=table.params["width"][c], radius=table.params["radius"][c],
                                       length=table.params["length"][c]), centre=table.origins[c, :2])
            for c in range(table.num_cells)
        ])
        table.params["roughness"] = np.zeros(table.num_cells)  # boxes are smooth
    world = World(table.num_cells, "cpu", terrain=None if boxes else path[request.param], origins=table.origins,
                  folds=table.params["spawn_fold"], stances=table.params["spawn_foot_x"], cell_boxes=per_world)
    world.capture()
    for _ in range(75):
        world.step()
    return request.param, table, world


def test_robot_stands_on_its_cell_floor(robots_at_origins):
    name, table, world = robots_at_origins
    q, bq = world.joint_q(), world.body_q()
    assert np.isfinite(q).all()
    up = np.array([0.0, 0.0, 1.0])
    from reference import quat_rotate

    for c in range(table.num_cells):
        o = table.origins[c]
        for body in (world.index.body("front_body"), world.index.body("back_body")):
            tilt = np.degrees(np.arccos(np.clip(quat_rotate(bq[c, body, 3:], up)[2], -1, 1)))
            # Upright: each half level, or tilted by the spawn fold's half angle where the torso starts folded.
            assert abs(tilt - np.degrees(table.params["spawn_fold"][c] / 2)) < 12.0, f"cell {c}: tilted {tilt:.0f} deg"
        assert abs(q[c, 1] - o[1]) < 0.1, f"cell {c}: drifted along y"
        feet = bq[c, list(world.index.foot_bodies), :3]
        if name.startswith("climb"):
            # Centred between the walls, feet on the floor given by the analytic junction profile.
            assert abs(q[c, 0] - o[0]) < 0.02, f"cell {c}: {q[c, 0] - o[0]:+.3f} m off centre"
            cell = T.ChimneyCell(width=table.params["width"][c], radius=table.params["radius"][c])
            height = lambda x, y, cell=cell: cell.floor_height(x)  # noqa: E731
            slack = 0.005 + table.params["roughness"][c]
        else:
            assert abs(q[c, 0] - o[0]) < 0.1, f"cell {c}: drifted along x"
            _, cell_height = T.walk_cell(T.WalkGridConfig(), int(table.level[c]), int(table.column[c]))
            height = lambda x, y, h=cell_height: np.maximum(h(x, y), 0.0)  # noqa: E731  (the ground plane)
            slack = 0.005
        # Every foot rests on the floor: its centre is one foot radius from the nearest floor point.
        gap = np.array([_distance_to_ground(f - o * [1, 1, 0], height) for f in feet]) - R
        assert np.all(np.abs(gap) < slack), f"cell {c}: feet {gap.round(4)} m off the floor"


def _distance_to_ground(p, height, half=0.04, step=0.002):
    """Distance from point ``p`` (cell frame) to the surface z = height(x, y), sampled densely around it."""
    g = np.arange(-half, half + step / 2, step)
    x, y = np.meshgrid(p[0] + g, p[1] + g, indexing="ij")
    z = height(x, y)
    return float(np.sqrt((x - p[0]) ** 2 + (y - p[1]) ** 2 + (z - p[2]) ** 2).min())
