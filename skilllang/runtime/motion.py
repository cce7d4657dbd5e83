"""Nominal motions of the subtasks as small pure functions: spiral, straight moves, rotations."""

from __future__ import annotations

import math

import numpy as np


def spiral_arc_length(theta: float, pitch: float) -> float:
    """Arc length of the Archimedean spiral r = b*theta (b = pitch / 2pi) from 0 to `theta`."""
    b = pitch / (2.0 * math.pi)
    return 0.5 * b * (theta * math.sqrt(1.0 + theta * theta) + math.asinh(theta))


def spiral_angle(distance: float, pitch: float) -> float:
    """The spiral angle at which the arc length equals `distance` (Newton on the exact length)."""
    if distance <= 0.0:
        return 0.0
    b = pitch / (2.0 * math.pi)
    # The far-field approximation s ~ b*theta^2/2 is a good start for Newton's method.
    theta = math.sqrt(2.0 * distance / b)
    for _ in range(30):
        f = spiral_arc_length(theta, pitch) - distance
        step = f / (b * math.sqrt(1.0 + theta * theta))
        theta = max(theta - step, 0.0)
        if abs(step) < 1e-12:
            break
    return theta


def spiral_point(t: float, speed: float, pitch: float) -> np.ndarray:
    """Tool x/y offset (m) of a spiral walked from its centre at constant path `speed` (m/s)."""
    theta = spiral_angle(speed * t, pitch)
    r = pitch * theta / (2.0 * math.pi)
    return np.array([r * math.cos(theta), r * math.sin(theta)])


def spiral_radius(t: float, speed: float, pitch: float) -> float:
    """Radius (m) reached by the spiral after `t` seconds."""
    return pitch * spiral_angle(speed * t, pitch) / (2.0 * math.pi)


def spiral_increment(t: float, dt: float, speed: float, pitch: float) -> np.ndarray:
    """Tool-frame translation (3,) that moves the tool along the spiral from t to t + dt."""
    d = spiral_point(t + dt, speed, pitch) - spiral_point(t, speed, pitch)
    return np.array([d[0], d[1], 0.0])


def straight_increment(offset: np.ndarray, done: float, step: float) -> tuple[np.ndarray, float]:
    """Next increment of a straight move of `offset` (m) of which `done` (m) is covered.

    Returns the increment and the new covered length; the last increment is shortened so the
    move ends exactly at `offset`."""
    length = float(np.linalg.norm(offset))
    if length == 0.0 or done >= length:
        return np.zeros(3), done
    ds = min(step, length - done)
    return offset / length * ds, done + ds


def near_wrist_limit(
    angle: float, velocity: float, limits: tuple[float, float], margin: float
) -> bool:
    """True when the wrist is within `margin` of the limit it is turning towards."""
    lo, hi = limits
    if velocity > 0.0:
        return angle >= hi - margin
    if velocity < 0.0:
        return angle <= lo + margin
    return False  # not turning: no limit is being approached
