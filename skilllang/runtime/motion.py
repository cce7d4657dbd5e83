"""Nominal motions of the subtasks as small pure functions: spiral, straight moves, rotations;
and the thread check of `screw_in ... pitch`."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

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


@dataclass
class AdvanceCheck:
    """Does a screwing hand follow its thread? A bolt in its thread advances one pitch per turn;
    one that turns on the block face, jams or slips back does not.

    Fed every turning cycle with the hand's position and approach axis (in a frame fixed to the
    counterpart: the interpreter uses the tool frame of the hand that holds it) and the angle it
    turned; every half turn, `update` returns the (turned, advanced, wanted) that fell short of
    `ratio * pitch` per turn, else None. Position and angle turned are both taken as means over
    the last `smoothing` cycles: a hand shaking along its axis (a few mm at 8 Hz with 0.5 N of
    sensor noise), sampled once, would read as a bolt stepping back; and a mean angle lags as
    much as the mean position, so a short grasp segment is not under-read. `release` ends a
    grasp segment: the open hand's moves are not the part's advance (the turn and advance so
    far are kept); `before_release` checks the turn so far when it is at least a quarter turn,
    so that a hand never lets go of a bolt that is not in its thread.
    """

    pitch: float  # m per turn
    ratio: float = 0.5
    smoothing: int = 25  # cycles: 0.5 s, whole periods of an 8 Hz shake
    turned: float = 0.0  # rad since the last check
    advanced: float = 0.0  # m along the approach axis since the last check
    _recent: deque[tuple[np.ndarray, float]] = field(default_factory=deque, repr=False)
    _angle: float = field(default=0.0, repr=False)  # turned within this grasp segment
    _last: tuple[np.ndarray, float] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.smoothing < 1:
            raise ValueError(f"smoothing must be at least one cycle, got {self.smoothing}")
        self._recent = deque(maxlen=self.smoothing)

    def release(self) -> None:
        self._recent.clear()
        self._angle = 0.0
        self._last = None

    def before_release(self, min_turn: float = 0.5 * math.pi
                       ) -> tuple[float, float, float] | None:
        """The check of the turn since the last one, due now because the hand is about to let
        go: a bolt that is not in its thread falls when it is released. Checked (and reset)
        once the hand has turned `min_turn` since the last check; a shorter turn carries over
        to the next segment, as it would have without a release."""
        if self.turned < min_turn:
            return None
        return self._verdict()

    def _verdict(self) -> tuple[float, float, float] | None:
        want = self.ratio * self.pitch * self.turned / (2.0 * math.pi)
        short = (self.turned, self.advanced, want) if self.advanced < want else None
        self.turned, self.advanced = 0.0, 0.0
        return short

    def update(self, position: np.ndarray, approach: np.ndarray, turn: float
               ) -> tuple[float, float, float] | None:
        if self._last is not None:  # the first cycle of a segment only sets the start
            self._angle += abs(turn)
        self._recent.append((np.asarray(position, dtype=float), self._angle))
        n = len(self._recent)
        mean = (sum(p for p, _ in self._recent) / n, sum(a for _, a in self._recent) / n)
        if self._last is not None:
            self.advanced += float(np.dot(mean[0] - self._last[0], approach))
            self.turned += mean[1] - self._last[1]
        self._last = mean
        if self.turned < math.pi:
            return None
        return self._verdict()
