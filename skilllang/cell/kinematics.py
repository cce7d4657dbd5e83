"""Forward kinematics, Jacobian and Newton IK of a 6R arm (pure numpy, warm-started per cycle).

PyBullet's damped IK needs hundreds of iterations to reach micrometres from a lagging joint
state; Newton steps from the previous cycle's solution converge in one or two."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def _rz_columns(r: np.ndarray, q: float) -> np.ndarray:
    """r @ Rot(z, q) without building Rot(z, q)."""
    c, s = np.cos(q), np.sin(q)
    out = r.copy()
    out[:, 0] = r[:, 0] * c + r[:, 1] * s
    out[:, 1] = r[:, 1] * c - r[:, 0] * s
    return out


def forward(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tool position and rotation, and every joint's axis and origin (world), for angles q."""
    n = len(q)
    r, p = chain.base_R, chain.base_p
    axes, origins = np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        p = p + r @ chain.offset_p[i]
        r = _rz_columns(r @ chain.offset_R[i], float(q[i]))
        axes[i], origins[i] = r[:, 2], p
    return p + r @ chain.tool_p, r @ chain.tool_R, axes, origins


def jacobian(tool_p: np.ndarray, axes: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (6, n) at the tool centre point: rows vx vy vz wx wy wz (world)."""
    return np.vstack([np.cross(axes, tool_p - origins).T, axes.T])


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (world) that turns r into r_target (exact log map)."""
    e = r_target @ r.T
    v = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    s = np.linalg.norm(v)
    c = 0.5 * (np.trace(e) - 1.0)
    if s < 1e-12:
        return v
    return v * (np.arctan2(s, c) / s)


def solve_ik(
    chain: Chain,
    position: np.ndarray,
    rotation: np.ndarray,
    q_start: np.ndarray,
    iterations: int = 4,
    tolerance: float = 1e-8,
) -> tuple[np.ndarray, float]:
    """Newton iterations from q_start to the tool pose; returns (q, residual in m + rad)."""
    q = np.array(q_start, dtype=float)
    err = np.inf
    for _ in range(iterations + 1):
        p, r, axes, origins = forward(chain, q)
        e = np.concatenate([position - p, rotation_error(rotation, r)])
        err = float(np.linalg.norm(e))
        if err < tolerance:
            break
        j = jacobian(p, axes, origins)
        # Tiny damping keeps the step finite near a singular wrist without slowing convergence.
        q = q + np.linalg.solve(j.T @ j + 1e-9 * np.eye(len(q)), j.T @ e)
    return q, err
