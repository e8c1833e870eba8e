"""Plain numpy references for the tests: quaternion algebra and the robot's forward kinematics from the spec."""

from __future__ import annotations

import numpy as np

from kleiyn_newton.robot import RobotSpec


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4) stored x, y, z, w."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64).copy()
    q[..., :3] *= -1.0
    return quat_rotate(q, v)


def to_frame(body_q: np.ndarray, frame: int, points: np.ndarray) -> np.ndarray:
    """World points (..., 3) expressed in the frame of body ``frame``; ``body_q`` is (links, 7) for one world."""
    p, q = body_q[frame, :3], body_q[frame, 3:]
    return quat_rotate_inv(q, np.asarray(points) - p)


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    if axis == "X":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "Y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    raise ValueError(axis)


def spec_fk(spec: RobotSpec, joint_pos: dict[str, float], root_pos=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    """World position of every link frame for a level root at ``root_pos`` and the given joint angles."""
    frames = {spec.root: (np.asarray(root_pos, dtype=np.float64), np.eye(3))}
    for j in spec.joints:
        p, r = frames[j.parent]
        child_p = p + r @ np.asarray(j.origin)
        child_r = r @ rot(j.axis, joint_pos.get(j.name, 0.0)) if j.axis else r
        frames[j.child] = (child_p, child_r)
    return {name: p for name, (p, _) in frames.items()}
