"""Forward kinematics, Jacobian and warm-started Newton IK of a 6R arm (plain floats, numpy)."""

# Why not PyBullet's IK: its damped solver needs hundreds of iterations to reach micrometres
# from a lagging joint state; Newton steps from the previous cycle's solution need one.

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TOLERANCE = 1e-8  # m + rad: a solve starting closer than this takes no Newton step


@dataclass(frozen=True)
class Chain:
    """Constant transforms of a serial arm whose joints all turn about their local z.

    Joint i's frame = previous frame * (offset_R[i], offset_p[i]) * Rot(z, q_i); the tool
    frame = last joint frame * (tool_R, tool_p); the first "previous frame" is the base."""

    base_R: np.ndarray  # (3, 3)
    base_p: np.ndarray  # (3,)
    offset_R: np.ndarray  # (n, 3, 3)
    offset_p: np.ndarray  # (n, 3)
    tool_R: np.ndarray
    tool_p: np.ndarray

    def __post_init__(self) -> None:
        # Plain-float copies for `forward`, which runs every control cycle for both arms.
        offsets = tuple((tuple(map(tuple, r.tolist())), tuple(p.tolist()))
                        for r, p in zip(self.offset_R, self.offset_p, strict=True))
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_base", (tuple(self.base_R.reshape(-1).tolist()),
                                           tuple(self.base_p.tolist())))
        object.__setattr__(self, "_tool", (tuple(self.tool_p.tolist()),
                                           tuple(map(tuple, self.tool_R.tolist()))))


Vec = tuple[float, float, float]
Mat = tuple[Vec, Vec, Vec]  # rows


def _fk(chain: Chain, q: list[float]) -> tuple[Vec, Mat, list[Vec], list[Vec]]:
    """`forward` in plain floats: tool position, tool rotation (rows), joint axes, origins."""
    base = chain._base  # type: ignore[attr-defined]
    (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz) = base
    axes, origins = [], []
    offsets = chain._offsets  # type: ignore[attr-defined]
    for (((c00, c01, c02), (c10, c11, c12), (c20, c21, c22)), (ox, oy, oz)), qi in zip(
            offsets, q, strict=True):
        px += r00 * ox + r01 * oy + r02 * oz
        py += r10 * ox + r11 * oy + r12 * oz
        pz += r20 * ox + r21 * oy + r22 * oz
        m00, m01 = r00 * c00 + r01 * c10 + r02 * c20, r00 * c01 + r01 * c11 + r02 * c21
        m10, m11 = r10 * c00 + r11 * c10 + r12 * c20, r10 * c01 + r11 * c11 + r12 * c21
        m20, m21 = r20 * c00 + r21 * c10 + r22 * c20, r20 * c01 + r21 * c11 + r22 * c21
        r02 = r00 * c02 + r01 * c12 + r02 * c22
        r12 = r10 * c02 + r11 * c12 + r12 * c22
        r22 = r20 * c02 + r21 * c12 + r22 * c22
        c, s = math.cos(qi), math.sin(qi)
        r00, r01 = m00 * c + m01 * s, m01 * c - m00 * s
        r10, r11 = m10 * c + m11 * s, m11 * c - m10 * s
        r20, r21 = m20 * c + m21 * s, m21 * c - m20 * s
        axes.append((r02, r12, r22))
        origins.append((px, py, pz))
    (tx, ty, tz), tool_r = chain._tool  # type: ignore[attr-defined]
    rows = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
    p = (px + r00 * tx + r01 * ty + r02 * tz, py + r10 * tx + r11 * ty + r12 * tz,
         pz + r20 * tx + r21 * ty + r22 * tz)
    r = tuple(tuple(a * tool_r[0][j] + b * tool_r[1][j] + c * tool_r[2][j] for j in range(3))
              for a, b, c in rows)
    return p, r, axes, origins  # type: ignore[return-value]


def forward(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tool position and rotation, and every joint's axis and origin (world), for angles q.

    Written out in plain floats: for 3x3 matrices that is twice as fast as numpy calls."""
    p, r, axes, origins = _fk(chain, np.asarray(q, dtype=float).tolist())
    return np.array(p), np.array(r), np.array(axes), np.array(origins)


def _jacobian(p: Vec, axes: list[Vec], origins: list[Vec]) -> list[list[float]]:
    """Geometric Jacobian (6 rows vx vy vz wx wy wz, world) at the tool centre point, in plain
    floats: z_i x (p - o_i) over z_i."""
    px, py, pz = p
    lin_x, lin_y, lin_z = [], [], []
    for (ax, ay, az), (ox, oy, oz) in zip(axes, origins, strict=True):
        dx, dy, dz = px - ox, py - oy, pz - oz
        lin_x.append(ay * dz - az * dy)
        lin_y.append(az * dx - ax * dz)
        lin_z.append(ax * dy - ay * dx)
    return [lin_x, lin_y, lin_z, [a[0] for a in axes], [a[1] for a in axes],
            [a[2] for a in axes]]


def _rotation_error(rt: list[list[float]] | Mat, r: list[list[float]] | Mat) -> Vec:
    """Rotation vector (world) that turns r into rt: the exact log map of rt r^T, in plain
    floats."""
    e = [[a[0] * b[0] + a[1] * b[1] + a[2] * b[2] for b in r] for a in rt]  # rt r^T
    vx = 0.5 * (e[2][1] - e[1][2])
    vy = 0.5 * (e[0][2] - e[2][0])
    vz = 0.5 * (e[1][0] - e[0][1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    if s < 1e-12:
        return vx, vy, vz
    f = math.atan2(s, 0.5 * (e[0][0] + e[1][1] + e[2][2] - 1.0)) / s
    return vx * f, vy * f, vz * f


def solve_ik(
    chain: Chain,
    position: np.ndarray,
    rotation: np.ndarray,
    q_start: np.ndarray,
    iterations: int = 4,
    tolerance: float = TOLERANCE,
    verify: bool = True,
) -> tuple[np.ndarray, float]:
    """Up to `iterations` Newton steps from q_start to the tool pose; returns (q, residual in
    m + rad, after the steps if `verify`, else before the last one). One step per control
    cycle suffices when warm-started: the error left is of the order of the square of the
    cycle's motion."""
    q = np.array(q_start, dtype=float)
    err = np.inf
    (x, y, z), rt = position.tolist(), rotation.tolist()
    for k in range(iterations + 1):
        # plain floats but for the solve: numpy costs more than the arithmetic at this size
        p, r, axes, origins = _fk(chain, q.tolist())
        e = [x - p[0], y - p[1], z - p[2], *_rotation_error(rt, r)]
        err = math.sqrt(sum(v * v for v in e))
        if err < tolerance or k == iterations:
            break
        j = np.array(_jacobian(p, axes, origins))
        # Tiny damping keeps the step finite near a singular wrist without slowing convergence.
        q = q + np.linalg.solve(j.T @ j + 1e-9 * np.eye(len(q)), j.T @ np.array(e))
        if not verify and k == iterations - 1:
            break  # skip the checking pass: the next cycle starts from here anyway
    return q, err
