"""Rotation and pose arithmetic for the cell (pure numpy): Rot(z) Rot(y) Rot(x), quaternions."""

from __future__ import annotations

import math

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_zyx(angles: np.ndarray) -> np.ndarray:
    """Rot(z, dz) Rot(y, dy) Rot(x, dx) for angles = (dx, dy, dz), as in method.md section 1."""
    return rot_z(float(angles[2])) @ rot_y(float(angles[1])) @ rot_x(float(angles[0]))


def quat_to_matrix(q: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, w >= 0)."""
    m = np.asarray(r, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q, dtype=float)
    out /= np.linalg.norm(out)
    return out if out[3] >= 0.0 else -out


def apply_increment(
    position: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    angles: np.ndarray,
    frame: str,
) -> tuple[np.ndarray, np.ndarray]:
    """x(t+1) = x + dx and R(t+1) = Rot(z)Rot(y)Rot(x) R, with the increment given in the tool
    frame ("tool": dx rotated into the base frame, rotation about the tool's own axes) or in the
    base frame ("world" / "base")."""
    if frame not in ("tool", "world", "base"):
        raise ValueError(f"unknown frame {frame!r}: expected 'tool', 'world' or 'base'")
    if not angles.any():
        return position + (rotation @ translation if frame == "tool" else translation), rotation
    if frame == "tool":
        # Every cycle for a moving hand: written out, numpy costs more than the arithmetic.
        r = rotation.tolist()
        tx, ty, tz = translation.tolist()
        return (np.array([position[0] + (r[0][0] * tx + r[0][1] * ty + r[0][2] * tz),
                          position[1] + (r[1][0] * tx + r[1][1] * ty + r[1][2] * tz),
                          position[2] + (r[2][0] * tx + r[2][1] * ty + r[2][2] * tz)]),
                np.array(_times_zyx(r, angles.tolist())))
    return position + translation, rot_zyx(angles) @ rotation  # world / base


def _times_zyx(r: list[list[float]], angles: list[float]) -> list[list[float]]:
    """r Rot(z) Rot(y) Rot(x) for angles = (dx, dy, dz), in plain floats (see rot_zyx)."""
    cx, sx = math.cos(angles[0]), math.sin(angles[0])
    cy, sy = math.cos(angles[1]), math.sin(angles[1])
    cz, sz = math.cos(angles[2]), math.sin(angles[2])
    inc = ((cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx),
           (sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx),
           (-sy, cy * sx, cy * cx))
    return [[a * inc[0][j] + b * inc[1][j] + c * inc[2][j] for j in range(3)] for a, b, c in r]


def rotation_angle(r: np.ndarray) -> float:
    """Angle of a rotation matrix, rad in [0, pi]."""
    c = (np.trace(r) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def wrench_to_frame(wrench: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Rotate a (6,) wrench given in a frame with axes `rotation` (columns, base) into base."""
    out = np.empty(6)
    out[:3] = rotation @ wrench[:3]
    out[3:] = rotation @ wrench[3:]
    return out
