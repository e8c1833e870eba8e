"""Static torque assessment of bracing (paper, "Assessment of Motor Torque Suitability"); no simulation.

One front leg braces its foot against the wall in front of it: the robot (20 kg in the paper's model, leg masses
neglected) hangs on its four feet in equal shares, each foot held by friction (coefficient 0.8) at the limit, so the
wall pushes on the foot with the normal force N = m g / (4 mu) (towards the robot) and the friction force
m g / 4 (upwards). With the collar held at zero the foot moves in the leg's sagittal plane; for every foot position
the leg can reach (knee bent its documented way, joints within their limits) the joint torques that hold the foot
still are tau = -J(p_foot)^T f_ext, J the 3x3 position Jacobian of the foot over (collar, hip, knee).

Maps the largest |tau| over the three joints against the hip-to-wall distance (horizontal, hip axis to wall
surface) and the foot's height relative to the hip, finds the curve C of the smallest such torque at each distance,
and writes the heat map with C (docs/torque_map.png) and the values along C (docs/torque_curve.csv; a Markdown
table on stdout).

``--feet 3`` is the stance of a climbing gait with one foot lifted (beyond the paper's model): the foot left alone
on its wall carries that wall's whole share, half the weight by friction at the limit, so twice the four-foot load
(docs/torque_map_3feet.png, docs/torque_curve_3feet.csv).

    python -m kleiyn_newton.analysis.torque [--out docs] [--mass 20] [--friction 0.8] [--feet 4]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kleiyn_newton import robot as R
from kleiyn_newton.cli import ArgumentParser, UserError, run_main
from kleiyn_newton.plotting import pyplot, save

LEG = "FL"  # the front-left leg bracing the front (+x) wall; the others are its mirror images
LEG_JOINTS = tuple(f"{LEG}_{kind}" for kind in R.LEG_JOINT_KINDS)  # collar, hip, knee
G = 9.81
PAPER_TORQUE_ALONG_C = 10.0  # [N m], "the maximum torque remains around 10 Nm" along C


# -- kinematics: the robot spec's numpy forward kinematics -------------------------------------------------------------


def joint_frames(q: dict[str, float]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
    """Positions and world axes of the leg's three joints and the foot centre, in the front body's frame."""
    frames = R.link_frames(q)
    pos, axes = {}, {}
    for name in LEG_JOINTS:
        joint = R.SPEC.joint(name)
        parent_p, parent_r = frames[joint.parent]
        pos[name] = parent_p + parent_r @ np.asarray(joint.origin)
        axes[name] = parent_r @ np.eye(3)["XYZ".index(joint.axis)]
    return pos, axes, frames[f"{LEG}_foot"][0]


def foot_position(q: dict[str, float]) -> np.ndarray:
    return joint_frames(q)[2]


def foot_jacobian(q: dict[str, float]) -> np.ndarray:
    """d p_foot / d (collar, hip, knee): for a revolute joint the column is axis x (p_foot - joint position)."""
    pos, axes, foot = joint_frames(q)
    return np.stack([np.cross(axes[n], foot - pos[n]) for n in LEG_JOINTS], axis=1)


def hip_position() -> np.ndarray:
    return joint_frames({})[0][f"{LEG}_hip"]


# -- the bracing model ----------------------------------------------------------------------------------------------


def bracing_force(mass: float, friction: float, feet: int = 4) -> np.ndarray:
    """Force of the front wall on one foot: normal (towards -x, the robot) and friction (up), friction at its limit.
    On 4 feet each carries a quarter of the weight; on 3 the foot alone on its wall carries half (the normal force
    is the same on both walls, so the wall with one foot holds as much by friction as the wall with two)."""
    if feet not in (3, 4):
        raise ValueError(f"a bracing stance stands on 3 or 4 feet, not {feet}")
    weight_share = mass * G / (4.0 if feet == 4 else 2.0)
    return np.array([-weight_share / friction, 0.0, weight_share])


def bracing_torques(q: dict[str, float], f_ext: np.ndarray) -> np.ndarray:
    """Joint torques (collar, hip, knee) that hold the foot against the external force: tau = -J^T f_ext."""
    return -foot_jacobian(q).T @ f_ext


def leg_angles(forward: float, height: float) -> dict[str, float] | None:
    """Collar at zero, the foot centre ``forward`` of and ``height`` above the hip axis; None where the leg cannot
    put it there with its knee bent its documented way and its joints within their limits."""
    try:
        hip, knee = R.leg_ik(-forward, -height)
    except ValueError:
        return None
    for name, value in ((f"{LEG}_hip", hip), (f"{LEG}_knee", knee)):
        joint = R.SPEC.joint(name)
        if not joint.lower <= value <= joint.upper:
            return None
    return {f"{LEG}_collar": 0.0, f"{LEG}_hip": hip, f"{LEG}_knee": knee}


@dataclass
class TorqueMap:
    wall_distance: np.ndarray  # [m] hip axis to wall surface, horizontal (columns)
    foot_height: np.ndarray  # [m] foot centre above the hip axis (rows)
    tau: np.ndarray  # [rows, columns, 3] collar, hip, knee torques; NaN where unreachable
    f_ext: np.ndarray

    @property
    def tau_max(self) -> np.ndarray:
        return np.abs(self.tau).max(axis=-1)

    def curve(self) -> list[dict]:
        """C: at each wall distance, the foot height below the hip with the smallest max |tau|. Below the hip the
        leg struts down onto the wall (the paper's bracing posture); the low-torque valley there is where the wall's
        force points at the hip. (Above the hip a second low pocket exists only next to the knee's limit.)"""
        rows = []
        tau_max = np.where((self.foot_height < 0.0)[:, None], self.tau_max, np.nan)
        for j, d in enumerate(self.wall_distance):
            column = tau_max[:, j]
            if np.all(np.isnan(column)):
                continue
            i = int(np.nanargmin(column))
            collar, hip, knee = self.tau[i, j]
            rows.append({"wall_distance": float(d), "foot_height": float(self.foot_height[i]),
                         "tau_max": float(column[i]), "collar": float(collar), "hip": float(hip), "knee": float(knee)})
        return rows


def torque_map(mass: float = 20.0, friction: float = 0.8, distances=None, heights=None,
               feet: int = 4) -> TorqueMap:
    distances = np.linspace(0.0, 0.50, 101) if distances is None else np.asarray(distances)
    heights = np.linspace(-0.50, 0.30, 161) if heights is None else np.asarray(heights)
    f_ext = bracing_force(mass, friction, feet)
    tau = np.full((len(heights), len(distances), 3), np.nan)
    for j, d in enumerate(distances):
        forward = d - R.FOOT_RADIUS  # the foot sphere touches the wall
        for i, h in enumerate(heights):
            q = leg_angles(forward, h)
            if q is not None:
                tau[i, j] = bracing_torques(q, f_ext)
    return TorqueMap(distances, heights, tau, f_ext)


def chimney_wall_distance(width: float) -> float:
    """Hip-to-wall distance of the straight robot centred in a chimney of this width."""
    return width / 2.0 - float(hip_position()[0])


# -- outputs ----------------------------------------------------------------------------------------------------------


def plot(tmap: TorqueMap, path: Path, mass: float, friction: float, feet: int = 4) -> Path:
    fig, ax = pyplot().subplots(figsize=(7.5, 5.5), dpi=120)
    peak = R.AK70_10.peak_torque
    mesh = ax.pcolormesh(tmap.wall_distance, tmap.foot_height, tmap.tau_max, shading="nearest", cmap="viridis",
                         vmin=0.0, vmax=peak)
    fig.colorbar(mesh, ax=ax, label=f"max |tau| over collar, hip, knee [N m] (clipped at the {peak:g} N m peak)")
    levels = [10.0, 20.0]
    contours = ax.contour(tmap.wall_distance, tmap.foot_height, tmap.tau_max, levels=levels, colors="white",
                          linewidths=0.8)
    ax.clabel(contours, fmt="%g N m", fontsize=8)
    curve = tmap.curve()
    ax.plot([r["wall_distance"] for r in curve], [r["foot_height"] for r in curve], "r-", lw=2, label="curve C")
    for width in (0.80, 0.90, 1.00, 1.10):
        d = chimney_wall_distance(width)
        ax.axvline(d, color="0.8", ls=":", lw=0.8)
        ax.text(d, tmap.foot_height[-1], f"{width:.2f} m", rotation=90, va="top", ha="right", fontsize=7, color="0.9")
    ax.set_xlabel("hip-to-wall distance [m]")
    ax.set_ylabel("foot height above the hip [m]")
    load = "on 4 feet" if feet == 4 else "on 3 feet, the foot alone on its wall"
    ax.set_title(f"Bracing torque of one leg: {mass:g} kg {load}, friction {friction:g} (grey: unreachable)",
                 fontsize=None if feet == 4 else 9)
    ax.set_facecolor("0.5")
    ax.legend(loc="lower right")
    return save(fig, path)


def write_curve(rows: list[dict], path: Path) -> Path:
    keys = ["wall_distance", "foot_height", "tau_max", "collar", "hip", "knee"]
    lines = [",".join(keys)] + [",".join(f"{r[k]:.4f}" for k in keys) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def markdown_table(rows: list[dict], every: float = 0.05) -> str:
    out = ["| hip-to-wall [m] | foot height [m] | max abs tau [N m] | collar | hip | knee |", "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["wall_distance"]
        if abs(d / every - round(d / every)) < 1e-6:
            out.append(f"| {d:.2f} | {r['foot_height']:+.3f} | {r['tau_max']:.1f} | {r['collar']:+.1f} | "
                       f"{r['hip']:+.1f} | {r['knee']:+.1f} |")
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.torque", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="docs", help="directory for torque_map.png and torque_curve.csv (default: docs)")
    p.add_argument("--mass", type=float, default=20.0, help="robot mass of the model [kg] (paper: 20)")
    p.add_argument("--friction", type=float, default=0.8, help="foot-wall friction coefficient (paper: 0.8)")
    p.add_argument("--feet", type=int, choices=(4, 3), default=4,
                   help="4: the load shared by four feet (paper); 3: one foot lifted, the leg alone on its wall")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.mass <= 0 or args.friction <= 0:
        raise UserError("--mass and --friction must be positive")
    out = Path(args.out)
    tmap = torque_map(args.mass, args.friction, feet=args.feet)
    rows = tmap.curve()
    suffix = "" if args.feet == 4 else "_3feet"
    png = plot(tmap, out / f"torque_map{suffix}.png", args.mass, args.friction, args.feet)
    csv = write_curve(rows, out / f"torque_curve{suffix}.csv")
    foot = "each foot" if args.feet == 4 else "the foot alone on its wall"
    print(f"force on {foot}: normal {-tmap.f_ext[0]:.1f} N, friction {tmap.f_ext[2]:.1f} N")
    print(markdown_table(rows))
    tau_c = np.array([r["tau_max"] for r in rows])
    paper = f"paper: about {PAPER_TORQUE_ALONG_C:g} N m" + ("" if args.feet == 4 else " on 4 feet")
    print(f"along C: max |tau| {tau_c.min():.1f} .. {tau_c.max():.1f} N m ({paper}; the motor's peak "
          f"{R.AK70_10.peak_torque:g} N m)")
    print(f"wrote {png} and {csv}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
