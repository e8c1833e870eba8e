"""Terrain geometry: the CGCL chimney cell, its curriculum grid, and the walking terrains (trimesh meshes + cell
tables). ``kleiyn_newton.assets.terrain`` writes them to USD; the environments read the cell tables back from it.

Chimney cell (paper, "Contact-Guided Curriculum Learning"): two parallel walls along y facing each other across a
gap ``width`` (between the wall surfaces) in x, ``height`` tall and ``length`` long, standing on the floor (the
ground plane, z = 0). Each wall's junction with the floor is a quarter ellipse of vertical radius ``arc_height``
(1.0 m) and horizontal radius ``radius`` (r; 0 gives a sharp corner), so the floor between the walls is U-shaped.
Each wall is a closed solid (Newton's mesh collision is one-sided: every face the robot can reach points outward).
Wall roughness is a seeded, bounded displacement of the inner face along its normal (value noise on a lattice of
spacing ``roughness_scale``, amplitude ``roughness``).

A grid holds cells as levels x columns, as legged_gym's terrain does; each cell has an origin, where a robot starts
in its standing pose, so a curriculum moves a world between cells by choosing another origin at its reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from kleiyn_newton.robot import FOOT_LINKS, FOOT_RADIUS, HIP_X, STANDING_HEIGHT, fold_to_fit, link_frames, spawn_pose

# ---------------------------------------------------------------------------------------------------------------------
# Chimney cell
# ---------------------------------------------------------------------------------------------------------------------

ARC_SEGMENTS = 32  # chord sagitta < 0.5 mm for r = 0.3 m at the tight (floor) end of the arc
WALL_THICKNESS = 0.2


@dataclass(frozen=True)
class ChimneyCell:
    width: float = 1.0  # [m] gap between the two wall surfaces
    radius: float = 0.30  # [m] horizontal radius r of the junction ellipse
    roughness: float = 0.0  # [m] bound of the wall-surface displacement
    roughness_scale: float = 0.30  # [m] lattice spacing of the displacement noise
    length: float = 3.5  # [m] along y; the real robot fell off a wall's edge, so walls are finite
    height: float = 4.0  # [m] wall top
    arc_height: float = 1.0  # [m] vertical radius of the junction ellipse
    seed: int = 0

    def __post_init__(self):
        if not 0.2 < self.width < 3.0:
            raise ValueError(f"chimney width {self.width} m outside (0.2, 3.0)")
        if not 0.0 <= self.radius < self.width / 2:
            raise ValueError(f"junction radius {self.radius} m must be in [0, width/2)")
        if self.roughness < 0 or self.roughness_scale <= 0 or self.length <= 0:
            raise ValueError("roughness must be >= 0, roughness_scale and length > 0")

    def floor_height(self, x: np.ndarray | float) -> np.ndarray:
        """Height of the U-shaped floor at lateral offset ``x`` from the cell centre (smooth cell, no roughness)."""
        d = self.width / 2 - np.abs(np.asarray(x, dtype=np.float64))  # distance from the nearer wall
        if self.radius == 0.0:
            return np.where(d >= 0, 0.0, self.height)
        c = np.clip((self.radius - d) / self.radius, 0.0, 1.0)
        return np.where(d < 0, self.height, self.arc_height * (1.0 - np.sqrt(1.0 - c * c)))

    def profile(self) -> tuple[np.ndarray, np.ndarray, int]:
        """The left (-x) wall's cross-section in the (x, z) plane, a counter-clockwise polygon: the inner face from
        the arc's floor end up to the wall top, then the outer top and bottom corners (the bottom edge closes it).
        Returns (points (P, 2), inner-face normals (I, 2) pointing into the gap, I = inner-face point count)."""
        w2, r, rv, h = self.width / 2, self.radius, self.arc_height, self.height
        phi = np.linspace(math.pi / 2, 0.0, ARC_SEGMENTS + 1)
        arc = np.stack([-w2 + r - r * np.cos(phi), rv - rv * np.sin(phi)], axis=1)
        # Inner-face normals (pointing into the gap) of the ellipse (x-cx)^2/r^2 + (z-cz)^2/rv^2 = 1 are -grad.
        if r > 0:
            n_arc = np.stack([np.cos(phi) / r, np.sin(phi) / rv], axis=1)
        else:
            n_arc = np.tile([1.0, 0.0], (len(phi), 1))
        n_arc /= np.linalg.norm(n_arc, axis=1, keepdims=True)
        dz = self._face_spacing()
        nz = max(1, math.ceil((h - rv) / dz)) if self.roughness > 0 else 1
        zs = np.linspace(rv, h, nz + 1)[1:]
        face = np.stack([np.full_like(zs, -w2), zs], axis=1)
        inner = np.concatenate([arc, face])
        normals = np.concatenate([n_arc, np.tile([1.0, 0.0], (len(zs), 1))])
        outer = np.array([[-w2 - WALL_THICKNESS, h], [-w2 - WALL_THICKNESS, 0.0]])
        return np.concatenate([inner, outer]), normals, len(inner)

    def _face_spacing(self) -> float:
        return min(0.1, self.roughness_scale / 3.0)

    def displacement(self, y: np.ndarray, z: np.ndarray, side: int) -> np.ndarray:
        """Roughness displacement [m] along the inner-face normal at (y, z) of wall ``side`` (-1 left, +1 right):
        value noise in [-roughness, roughness], zero at the floor (it fades in over the lowest 0.1 m)."""
        if self.roughness == 0.0:
            return np.zeros(np.broadcast(y, z).shape)
        s = self.roughness_scale
        rng = np.random.default_rng([self.seed, 0 if side < 0 else 1])
        ny, nz = math.ceil(self.length / s) + 2, math.ceil(self.height / s) + 2
        lattice = rng.uniform(-1.0, 1.0, size=(ny, nz))
        n = value_noise((np.asarray(y) + self.length / 2) / s, np.asarray(z) / s, lattice)
        return self.roughness * n * _smoothstep(np.clip(np.asarray(z) / 0.1, 0.0, 1.0))


def _smoothstep(t):
    return t * t * (3.0 - 2.0 * t)


def chimney_wall(cell: ChimneyCell, side: int, centre=(0.0, 0.0)) -> trimesh.Trimesh:
    """One wall of a cell as a closed, outward-facing triangle mesh; ``side`` -1 is the -x wall, +1 the +x wall."""
    pts, normals, n_inner = cell.profile()
    p = len(pts)
    ny = max(1, math.ceil(cell.length / cell._face_spacing())) if cell.roughness > 0 else 1
    ys = np.linspace(-cell.length / 2, cell.length / 2, ny + 1)
    # Stations along y: the profile, its inner face displaced along the face normal.
    disp = cell.displacement(ys[:, None], pts[None, :n_inner, 1], side)  # (stations, inner points)
    xz = np.repeat(pts[None], len(ys), axis=0)
    xz[:, :n_inner] += disp[..., None] * normals[None]
    verts = np.stack([xz[..., 0], np.repeat(ys[:, None], p, axis=1), xz[..., 1]], axis=-1)
    faces = []
    idx = lambda k, i: k * p + (i % p)  # noqa: E731
    for k in range(len(ys) - 1):
        for i in range(p):  # the closed profile: edge i -> i+1, wrapping the bottom edge
            a, b, c, d = idx(k, i), idx(k, i + 1), idx(k + 1, i + 1), idx(k + 1, i)
            faces += [(a, c, b), (a, d, c)]
    # End caps: a fan from the outer-bottom corner, which sees every other profile point.
    apex = p - 1
    for k, flip in ((0, False), (len(ys) - 1, True)):
        for i in range(p - 2):
            tri = (idx(k, apex), idx(k, i), idx(k, i + 1))
            faces.append(tri[::-1] if flip else tri)
    v = verts.reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64)
    if side > 0:  # mirror the left wall: x -> -x, and reverse the winding to keep faces outward
        v = v * np.array([-1.0, 1.0, 1.0])
        f = f[:, ::-1]
    v = v + np.array([centre[0], centre[1], 0.0])
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    if mesh.volume < 0:  # orientation is fixed by construction; this guards the construction itself
        raise AssertionError("chimney wall mesh is inside out")
    return mesh


def chimney_walls(cell: ChimneyCell, centre=(0.0, 0.0)) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    return chimney_wall(cell, -1, centre), chimney_wall(cell, +1, centre)


# Four slabs stay within 11.2 mm of the r = 0.3 m ellipse, never inside it, and meet the floor at 18 degrees (6:
# 5.1 mm and 10 degrees; 12: 1.3 mm and 4 degrees; see arc_slab_faces). On an H100 4096 robots standing on 4 slabs
# and 1 m wall tiles ran at 74 % of flat ground, on 5 at 69 %, on 6 and 0.5 m tiles at 62 %: the contacts the standing
# feet make with close slabs, not the box count, set the rate (docs/terrain.md, "Tangent slabs").
BOX_ARC_SEGMENTS = 4
BOX_FIELDS = ("x", "y", "z", "pitch", "hx", "hy", "hz")  # one row of cell_boxes


def arc_slab_faces(cell: ChimneyCell, segments: int = BOX_ARC_SEGMENTS) -> np.ndarray:
    """The left (-x) wall's junction as ``segments`` straight faces in the (x, z) plane: (segments + 1, 2) corners,
    from the floor (z = 0) to the wall plane (x = -w/2).

    Each face lies on a tangent of the ellipse, so the gap is nowhere narrower than the ellipse's: inscribed chords
    would stand into it by their sagitta (4 chords: 11.7 mm, which put the robot's torso ends, at 0 clearance in the
    narrowest level-0 cell, on the arc). The tangents touch the ellipse where it runs parallel to the chords between
    angles evenly spaced in (i / segments)^1.5, denser near the floor, where the ellipse bends most (its radius of
    curvature there is r^2 / rv, 9 cm at r = 0.3 m, against rv^2 / r at the wall). Neighbouring faces meet where
    their tangents cross; the first starts on the floor, the last ends on the wall plane below the arc's top (for
    r = 0.3 m with 4 faces at 0.86 m), where the wall's face boxes begin."""
    w2, r, rv = cell.width / 2, cell.radius, cell.arc_height
    if r == 0.0:  # a sharp corner: the arc is the wall's lowest part, its faces stacked on the wall plane
        return np.stack([np.full(segments + 1, -w2), np.linspace(0.0, rv, segments + 1)], axis=1)
    phi = math.pi / 2 * (1.0 - (np.arange(segments + 1) / segments) ** 1.5)  # floor end (pi/2) to wall end (0)
    # The tangent parallel to the chord from phi[i] to phi[i + 1]: for the ellipse (x, z) = c - (r cos t, rv sin t)
    # the tangent direction is (r sin t, -rv cos t), parallel to the chord (r (cos a - cos b), rv (sin a - sin b))
    # at t = (a + b) / 2.
    t = (phi[:-1] + phi[1:]) / 2.0
    touch = np.stack([-w2 + r - r * np.cos(t), rv - rv * np.sin(t)], axis=1)
    normal = np.stack([np.cos(t) / r, np.sin(t) / rv], axis=1)  # into the gap (the ellipse's inward gradient)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset = np.sum(normal * touch, axis=1)  # line i: normal[i] . x = offset[i]
    corners = [np.array([offset[0] / normal[0, 0], 0.0])]  # on the floor, z = 0
    for i in range(segments - 1):
        corners.append(np.linalg.solve(normal[i : i + 2], offset[i : i + 2]))
    corners.append(np.array([-w2, (offset[-1] + normal[-1, 0] * w2) / normal[-1, 1]]))  # on the wall, x = -w2
    return np.asarray(corners)


def cell_boxes(cell: ChimneyCell, centre=(0.0, 0.0), segments: int = BOX_ARC_SEGMENTS,
               tiles: tuple[int, int] = (1, 1)) -> np.ndarray:
    """A cell as boxes, for MuJoCo's own collision: per wall its face above the arc as ``tiles`` (along y, along z)
    boxes, and one slab behind each face of arc_slab_faces. With more than one tile the face carries the cell's
    roughness: each tile stands out of the wall by the displacement at its centre (piecewise constant, so bounded
    and seeded as the meshes'; the arc stays smooth); one tile is the smooth wall. The face starts where the arc's
    slabs end on the wall plane. Rows as BOX_FIELDS: centre, the rotation about +y (radians), half-extents; the same
    count, 2 x (tiles + segments), for every cell, so that a world can be given another cell by moving and resizing
    its boxes."""
    w2, h, t, half_y = cell.width / 2, cell.height, WALL_THICKNESS, cell.length / 2
    ny, nz = tiles
    if ny < 1 or nz < 1:
        raise ValueError(f"tiles must be positive counts, got {tiles}")
    arc = arc_slab_faces(cell, segments)  # left wall, floor end first
    z0 = float(arc[-1, 1])  # the face boxes' bottom
    ty, tz = cell.length / ny, (h - z0) / nz
    yc = -half_y + ty * (np.arange(ny) + 0.5)
    zc = z0 + tz * (np.arange(nz) + 0.5)
    rows = []
    for side in (-1.0, 1.0):
        rough = ny * nz > 1
        d = cell.displacement(yc[:, None], zc[None, :], int(side)) if rough else np.zeros((ny, nz))
        for i in range(ny):
            for j in range(nz):  # inner face at x = side (w/2 - d): d > 0 stands into the gap
                rows.append((side * (w2 - d[i, j] + t / 2), yc[i], zc[j], 0.0, t / 2, ty / 2, tz / 2))
        pts = arc * np.array([-side, 1.0])  # the right wall mirrors the left
        for p0, p1 in zip(pts[:-1], pts[1:]):
            dp = p1 - p0
            c = float(np.hypot(*dp))
            n = np.array([dp[1], -dp[0]]) / c * -side  # unit normal of the face pointing into the gap
            mid = (p0 + p1) / 2 - n * t / 2
            # The box's local z axis, R_y(pitch) (0, 0, 1) = (sin, cos), points out of the gap: its +z face is inside
            # the wall, its -z face on the arc's face.
            rows.append((mid[0], 0.0, mid[1], math.atan2(-n[0], -n[1]), c / 2, half_y, t / 2))
    out = np.asarray(rows, dtype=np.float64)
    out[:, 0] += centre[0]
    out[:, 1] += centre[1]
    return out


def box_poses(rows: np.ndarray) -> np.ndarray:
    """Newton transforms (px, py, pz, qx, qy, qz, qw) of cell_boxes rows: the centre, and the rotation about +y."""
    rows = np.asarray(rows, dtype=np.float64)
    half = rows[..., 3:4] / 2
    zero = np.zeros_like(half)
    return np.concatenate([rows[..., :3], zero, np.sin(half), zero, np.cos(half)], axis=-1)


SPAWN_MAX_SLOPE = math.radians(15.0)


def chimney_spawn(cell: ChimneyCell) -> tuple[float, float, float]:
    """Where and how the robot starts in a cell, standing on its floor: (waist height, waist fold, foot_x).

    Narrower than the straight torso, the robot starts folded into a "V" just enough to fit (robot.fold_to_fit).
    On a U floor whose flat bottom is narrower than the stance, it starts with its feet drawn in (robot.stance_pose)
    to where the floor slopes at most 15 degrees: placed on the steep arc, a PD-held foot slides and wedges the
    robot. The waist is as low as the feet allow without entering the floor."""
    fold = fold_to_fit(cell.width)
    foot_x = HIP_X
    if cell.radius > 0.0:
        # Slope of the arc at distance d from the wall: (rv / r) u / sqrt(1 - u^2) with u = (r - d) / r.
        s = math.tan(SPAWN_MAX_SLOPE) * cell.radius / cell.arc_height
        d = cell.radius * (1.0 - s / math.sqrt(1.0 + s * s))
        foot_x = min(HIP_X, cell.width / 2 - d)
    q, pitch = spawn_pose(fold, foot_x)
    frames = link_frames(q, pitch)
    height = 0.0
    for foot in FOOT_LINKS:
        x_f, _, z_f = frames[foot][0]
        # Lowest foot-centre height that keeps the sphere above every floor point within its radius.
        xs = np.linspace(x_f - FOOT_RADIUS, x_f + FOOT_RADIUS, 201)
        reach = np.sqrt(np.maximum(FOOT_RADIUS**2 - (xs - x_f) ** 2, 0.0))
        foot_z = max(FOOT_RADIUS, float(np.max(np.minimum(cell.floor_height(xs), 10.0) + reach)))
        height = max(height, foot_z - z_f)
    return height, fold, foot_x


# ---------------------------------------------------------------------------------------------------------------------
# Grids
# ---------------------------------------------------------------------------------------------------------------------


@dataclass
class TerrainGrid:
    """Meshes plus the cell table the environment reads. Cell ``c`` is at ``level[c]``, ``column[c]``; a robot
    starts there with its waist at ``origins[c]``. ``params`` holds per-cell arrays (e.g. width, radius)."""

    name: str
    num_levels: int
    num_columns: int
    origins: np.ndarray  # (cells, 3)
    level: np.ndarray  # (cells,) int
    column: np.ndarray  # (cells,) int
    params: dict[str, np.ndarray] = field(default_factory=dict)
    meshes: list[tuple[str, trimesh.Trimesh]] = field(default_factory=list)
    column_names: tuple[str, ...] = ()

    @property
    def num_cells(self) -> int:
        return len(self.origins)

    def cell(self, level: int, column: int) -> int:
        return int(np.flatnonzero((self.level == level) & (self.column == column))[0])

    def spawn(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        """World's spawn arguments for robots starting in ``cells``: waist origin, waist fold, foot stance."""
        return {"origins": self.origins[cells], "folds": self.params["spawn_fold"][cells],
                "stances": self.params["spawn_foot_x"][cells]}


@dataclass(frozen=True)
class ClimbGridConfig:
    """The CGCL curriculum: level k interpolates r and roughness from (r_start, 0) at level 0 to (r_end,
    roughness_max) at the last level; columns hold the training widths, ``wall_seeds`` times over: each repeat
    has walls of its own roughness seed (the first keeps the single grid's)."""

    levels: int = 10
    widths: tuple[float, ...] = (0.90, 0.95, 1.00, 1.05, 1.10)  # paper: 900 to 1100 mm
    radius_start: float = 0.30
    radius_end: float = 0.0
    # CHOICE: the paper gives no roughness values; up to 3 cm bumps on a 0.3 m lattice.
    roughness_max: float = 0.03
    roughness_scale: float = 0.30
    length: float = 3.5
    spacing: tuple[float, float] = (2.8, 5.0)  # cell pitch in x (across walls) and y (along walls)
    seed: int = 0
    # Columns per width: one roughness pattern per (level, width) lets a policy learn its few walls by heart.
    wall_seeds: int = 1

    @property
    def num_columns(self) -> int:
        return len(self.widths) * self.wall_seeds

    def cell(self, level: int, column: int) -> ChimneyCell:
        t = level / max(1, self.levels - 1)
        repeat, width = divmod(column, len(self.widths))
        return ChimneyCell(
            width=self.widths[width],
            radius=self.radius_start + t * (self.radius_end - self.radius_start),
            roughness=t * self.roughness_max,
            roughness_scale=self.roughness_scale,
            length=self.length,
            # Repeat j's walls as the single grid's of seed + 1000 j: far from the evaluation chimneys' seeds 0, 1, ...
            seed=(self.seed + 1000 * repeat) * 100003 + level * len(self.widths) + width,
        )


def chimney_grid(cfg: ClimbGridConfig = ClimbGridConfig(), name: str = "climb_grid") -> TerrainGrid:
    """Columns (widths, repeated ``wall_seeds`` times) along x, levels along y."""
    if cfg.wall_seeds < 1:
        raise ValueError(f"wall_seeds must be >= 1, got {cfg.wall_seeds}")
    cells = [(k, c) for k in range(cfg.levels) for c in range(cfg.num_columns)]
    return _chimney_table(name, [cfg.cell(k, c) for k, c in cells], cells, cfg.levels, cfg.num_columns, cfg.spacing)


def chimney_row(cells: list[ChimneyCell], name: str, spacing: float = 2.8) -> TerrainGrid:
    """Evaluation cells side by side along x (one level, a column each)."""
    return _chimney_table(name, cells, [(0, c) for c in range(len(cells))], 1, len(cells), (spacing, 0.0))


def _chimney_table(name, cells, coords, levels, columns, spacing) -> TerrainGrid:
    origins, folds, stances, meshes = [], [], [], []
    for cell, (k, c) in zip(cells, coords):
        centre = ((c - (columns - 1) / 2) * spacing[0], (k - (levels - 1) / 2) * spacing[1])
        z, fold, foot_x = chimney_spawn(cell)
        origins.append((centre[0], centre[1], z))
        folds.append(fold)
        stances.append(foot_x)
        left, right = chimney_walls(cell, centre)
        meshes += [(f"L{k:02d}_C{c:02d}_wall_left", left), (f"L{k:02d}_C{c:02d}_wall_right", right)]
    return TerrainGrid(
        name=name,
        num_levels=levels,
        num_columns=columns,
        origins=np.asarray(origins),
        level=np.asarray([k for k, _ in coords]),
        column=np.asarray([c for _, c in coords]),
        params={
            "width": np.asarray([c.width for c in cells]),
            "radius": np.asarray([c.radius for c in cells]),
            "roughness": np.asarray([c.roughness for c in cells]),
            "roughness_scale": np.asarray([c.roughness_scale for c in cells]),
            "seed": np.asarray([c.seed for c in cells], dtype=np.float64),  # the roughness field's
            "length": np.asarray([c.length for c in cells]),
            # The starting pose (robot.spawn_pose): waist fold and feet fore/aft of the waist.
            "spawn_fold": np.asarray(folds),
            "spawn_foot_x": np.asarray(stances),
        },
        meshes=meshes,
    )


EVAL_WIDTHS = (0.75, 0.80, 0.90, 1.00, 1.05, 1.10)
# What the evaluations' terrains are built for [m] (play.py and the analyses check their options against these).
EVAL_WIDTH_RANGE = (0.6, 2.0)  # chimney gap
EVAL_RADIUS_RANGE = (0.0, 0.5)  # wall-floor arc
EVAL_ROUGHNESS_RANGE = (0.0, 0.1)  # wall roughness amplitude
EVAL_STEP_RANGE = (0.02, 0.25)  # stairs riser


def eval_cells(cfg: ClimbGridConfig = ClimbGridConfig(), length: float | None = None) -> list[ChimneyCell]:
    """The evaluation chimneys: sharp corners (r = 0) and the roughness of the last training level."""
    last = cfg.cell(cfg.levels - 1, 0)
    return [replace(last, width=w, radius=0.0, length=length or cfg.length, seed=i) for i, w in enumerate(EVAL_WIDTHS)]


# ---------------------------------------------------------------------------------------------------------------------
# Walking terrains
# ---------------------------------------------------------------------------------------------------------------------

WALK_COLUMNS = ("flat", "rough", "stairs_up", "stairs_down")


@dataclass(frozen=True)
class WalkGridConfig:
    """Levels of difficulty x terrain types (legged_gym style). Rough ground: bumps of value noise up to
    ``rough_max`` high; stairs: concentric square steps of height up to ``step_max`` (the paper's outdoor test walked over
    ~150 mm steps), rising away from the centre (``stairs_up``: the robot starts in a pit and climbs out) or falling
    away from it (``stairs_down``: it starts on top)."""

    levels: int = 10
    cell_size: float = 8.0
    rough_max: float = 0.08
    rough_scale: float = 0.5
    rough_resolution: float = 0.1
    step_min: float = 0.05
    step_max: float = 0.16
    step_width: float = 0.35  # tread; KLEIYN is 0.76 m long
    plateau: float = 1.6  # side of the central square
    seed: int = 0

    def step_height(self, level: int) -> float:
        return self.step_min + (self.step_max - self.step_min) * level / max(1, self.levels - 1)

    def rough_amplitude(self, level: int) -> float:
        return self.rough_max * level / max(1, self.levels - 1)


def value_noise(u: np.ndarray, v: np.ndarray, lattice: np.ndarray) -> np.ndarray:
    """Smoothstep-interpolated lattice values at lattice coordinates (u, v): bounded by max |lattice|."""
    i = np.clip(np.floor(u).astype(int), 0, lattice.shape[0] - 2)
    j = np.clip(np.floor(v).astype(int), 0, lattice.shape[1] - 2)
    fu, fv = _smoothstep(np.clip(u - i, 0.0, 1.0)), _smoothstep(np.clip(v - j, 0.0, 1.0))
    return (lattice[i, j] * (1 - fu) * (1 - fv) + lattice[i + 1, j] * fu * (1 - fv)
            + lattice[i, j + 1] * (1 - fu) * fv + lattice[i + 1, j + 1] * fu * fv)  # fmt: skip


def rough_height(size: float, amplitude: float, scale: float, seed):
    """Height function (x, y relative to the cell centre) of rough ground: value noise in [0, amplitude] (bumps on
    the ground plane, which would hide any hollow below it), faded to zero within 0.5 m of the cell border so that
    neighbours and the ground plane meet it flush."""
    m = math.ceil(size / scale) + 2
    lattice = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(m, m))

    def height(x, y):
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        z = value_noise((x + size / 2) / scale, (y + size / 2) / scale, lattice)
        border = np.minimum.reduce([x + size / 2, size / 2 - x, y + size / 2, size / 2 - y])
        return amplitude * 0.5 * (z + 1.0) * _smoothstep(np.clip(border / 0.5, 0.0, 1.0))

    return height


def rough_ground(size: float, amplitude: float, scale: float, resolution: float, seed, centre) -> trimesh.Trimesh:
    """A square slab whose top follows :func:`rough_height`, closed by a box below."""
    n = max(2, math.ceil(size / resolution))
    g = np.linspace(-size / 2, size / 2, n + 1)
    x, y = np.meshgrid(g, g, indexing="ij")
    z = rough_height(size, amplitude, scale, seed)(x, y)
    top = np.stack([x.ravel() + centre[0], y.ravel() + centre[1], z.ravel()], axis=1)
    k = lambda a, b: a * (n + 1) + b  # noqa: E731
    faces = []
    for a in range(n):
        for b in range(n):
            faces += [(k(a, b), k(a + 1, b), k(a + 1, b + 1)), (k(a, b), k(a + 1, b + 1), k(a, b + 1))]
    slab = trimesh.Trimesh(vertices=top, faces=np.asarray(faces), process=False)
    # Close it: a box below the surface (its top face hidden a hair under the lowest surface point).
    depth = 0.5
    base = trimesh.creation.box(extents=(size, size, depth))
    base.apply_translation((centre[0], centre[1], -depth / 2 - 1e-3))
    return trimesh.util.concatenate([slab, base])


def stairs_height(size: float, step: float, width: float, plateau: float, up: bool):
    """Height function (x, y relative to the cell centre) of :func:`pyramid_stairs`."""
    rings = max(1, int((size / 2 - plateau / 2) // width))

    def height(x, y):
        r = np.maximum(np.abs(np.asarray(x, dtype=np.float64)), np.abs(np.asarray(y, dtype=np.float64)))
        k = np.clip(np.floor((r - plateau / 2) / width) + 1, 0, rings)  # ring index, 0 on the plateau
        k = np.where(r >= size / 2, -1 if up else rings + 1, k)  # outside the cell: the ground
        return np.where(r >= size / 2, 0.0, (k if up else rings + 1 - k) * step)

    return height


def pyramid_stairs(size: float, step: float, width: float, plateau: float, up: bool, centre) -> trimesh.Trimesh:
    """Concentric square steps. ``up=False`` (stairs_down): a pyramid, the plateau highest. ``up=True`` (stairs_up):
    a pit, the plateau at floor level and each ring ``step`` higher than the one inside it."""
    rings = max(1, int((size / 2 - plateau / 2) // width))
    boxes = []
    if up:
        # Ring k spans |x|,|y| in [plateau/2 + k*width, size/2], height (k + 1) * step: stacked square frames.
        for k in range(rings):
            inner = plateau / 2 + k * width
            h = step
            for sx, sy, ex, ey in (
                (0.0, (inner + size / 2) / 2, size, size / 2 - inner),  # +y band
                (0.0, -(inner + size / 2) / 2, size, size / 2 - inner),  # -y band
                ((inner + size / 2) / 2, 0.0, size / 2 - inner, 2 * inner),  # +x band
                (-(inner + size / 2) / 2, 0.0, size / 2 - inner, 2 * inner),  # -x band
            ):
                b = trimesh.creation.box(extents=(ex, ey, h))
                b.apply_translation((centre[0] + sx, centre[1] + sy, k * step + h / 2))
                boxes.append(b)
    else:
        for k in range(rings + 1):
            half = size / 2 - k * width
            b = trimesh.creation.box(extents=(2 * half, 2 * half, step))
            b.apply_translation((centre[0], centre[1], k * step + step / 2))
            boxes.append(b)
    return trimesh.util.concatenate(boxes)


def walk_cell(cfg: WalkGridConfig, level: int, column: int, centre=(0.0, 0.0)):
    """(mesh, or None on flat ground; height function relative to the cell centre) of one walking cell."""
    kind = WALK_COLUMNS[column]
    h, a = cfg.step_height(level), cfg.rough_amplitude(level)
    if kind == "rough" and a > 0:
        seed = [cfg.seed, level]
        mesh = rough_ground(cfg.cell_size, a, cfg.rough_scale, cfg.rough_resolution, seed, centre)
        return mesh, rough_height(cfg.cell_size, a, cfg.rough_scale, seed)
    if kind.startswith("stairs"):
        up = kind == "stairs_up"
        mesh = pyramid_stairs(cfg.cell_size, h, cfg.step_width, cfg.plateau, up, centre)
        return mesh, stairs_height(cfg.cell_size, h, cfg.step_width, cfg.plateau, up)
    return None, lambda x, y: np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)


def walk_grid(cfg: WalkGridConfig = WalkGridConfig(), name: str = "walk_grid",
              columns: tuple[str, ...] = WALK_COLUMNS) -> TerrainGrid:
    """Types (columns, of WALK_COLUMNS) along y, levels along x; the cells tile the plane edge to edge. Robots start
    at the centre of their cell in the default pose, their waist STANDING_HEIGHT above the highest ground under their
    feet."""
    if unknown := set(columns) - set(WALK_COLUMNS):
        raise ValueError(f"walking terrain types {sorted(unknown)}: not among {WALK_COLUMNS}")
    origins, meshes, level, column, step, rough = [], [], [], [], [], []
    feet = np.array([link_frames()[f][0] for f in FOOT_LINKS])
    for k in range(cfg.levels):
        for c, kind in enumerate(columns):
            centre = ((k - (cfg.levels - 1) / 2) * cfg.cell_size, (c - (len(columns) - 1) / 2) * cfg.cell_size)
            mesh, height = walk_cell(cfg, k, WALK_COLUMNS.index(kind), centre)
            if mesh is not None:
                meshes.append((f"L{k:02d}_C{c:02d}_{kind}", mesh))
            ground = max(0.0, float(np.max(height(feet[:, 0], feet[:, 1]))))
            origins.append((centre[0], centre[1], STANDING_HEIGHT + ground))
            level.append(k)
            column.append(c)
            step.append(cfg.step_height(k) if kind.startswith("stairs") else 0.0)
            rough.append(cfg.rough_amplitude(k) if kind == "rough" else 0.0)
    n = len(level)
    return TerrainGrid(
        name=name,
        num_levels=cfg.levels,
        num_columns=len(columns),
        origins=np.asarray(origins),
        level=np.asarray(level),
        column=np.asarray(column),
        params={
            "step_height": np.asarray(step),
            "roughness": np.asarray(rough),
            "cell_size": np.full(n, cfg.cell_size),
            "spawn_fold": np.zeros(n),
            "spawn_foot_x": np.full(n, HIP_X),
        },
        meshes=meshes,
        column_names=tuple(columns),
    )


def walk_eval_grid(kind: str, step: float, size: float = WalkGridConfig.cell_size,
                   cfg: WalkGridConfig = WalkGridConfig()) -> TerrainGrid:
    """One walking cell for evaluations: ``kind`` (stairs_up, stairs_down) with every riser ``step`` high, ``size``
    wide (the stairs end in a drop to the ground at its edge: make it wider than an episode walks)."""
    if not kind.startswith("stairs"):
        raise ValueError(f"walk_eval_grid builds stairs, not {kind!r} (flat ground needs no terrain)")
    one = replace(cfg, levels=1, step_min=step, step_max=step, cell_size=size)
    return walk_grid(one, name="walk_eval", columns=(kind,))
