"""The wrist force/torque sensor model: cycle average, low-pass, delay, noise, gain, tare."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

STILL_CYCLES = 15  # cycles a tare averages the noise over: all of the cell's settling cycles


def lowpass_alpha(period: float, time_constant: float) -> float:
    """Weight of the new sample in a first-order low-pass sampled every `period`."""
    if time_constant <= 0.0:
        return 1.0
    return float(1.0 - np.exp(-period / time_constant))


@dataclass
class WristSensor:
    """Turns the mean raw wrench of one control cycle into the reported, tared reading.

    raw: load the environment (and gravity) exerts on the gripper side, sensor frame. Steps:
    gain (calibration), + white noise, low-pass, `delay` cycles of delay, - tare, + offset.
    With `gravity_model`, the reading also loses the change of the load's weight since the
    tare: the weight of `load_mass` at `load_com` (sensor frame) seen in the sensor's current
    `rotation` (world from sensor) less the same at the tare.
    A non-finite raw value stays non-finite (the filter state is poisoned on purpose)."""

    alpha: float
    delay: int
    gain: float = 1.0
    noise: float = 0.0  # N per force axis; torque axes get 0.02 m times this
    offset: np.ndarray = field(default_factory=lambda: np.zeros(6))
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    _state: np.ndarray | None = None
    _queue: deque = field(default_factory=deque)
    _tare: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _reported: np.ndarray = field(default_factory=lambda: np.zeros(6))
    gravity_model: bool = False
    gravity: float = -9.81  # m/s^2 along world z
    load_mass: float = 0.0  # kg below the sensor: gripper and held part
    load_com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m, sensor frame
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # world from sensor, now
    _tare_weight: np.ndarray = field(default_factory=lambda: np.zeros(6))
    # the noise's own part of the reading (the filter and the delay are linear), and its last
    # few values: what a tare averaged over still cycles keeps of it (`still_reading`)
    _noise_state: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _noise_queue: deque = field(default_factory=deque)
    _noise_reported: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _recent_noise: deque = field(default_factory=lambda: deque(maxlen=STILL_CYCLES))

    def reset(self, raw: np.ndarray) -> None:
        """Start with the filter settled on `raw` and the delay line full of it."""
        measured = self.gain * np.asarray(raw, dtype=float)
        self._state = measured.copy()
        self._queue = deque([measured.copy() for _ in range(self.delay)])
        self._reported = measured.copy()
        self._noise_state = np.zeros(6)
        self._noise_queue = deque([np.zeros(6) for _ in range(self.delay)])
        self._noise_reported = np.zeros(6)
        self._recent_noise.clear()

    def update(self, raw_mean: np.ndarray, samples: int) -> None:
        """Feed one control cycle's mean raw wrench (averaged over `samples` physics steps)."""
        measured = self.gain * raw_mean
        if self.noise > 0.0:
            scale = self.noise / np.sqrt(max(samples, 1))  # the mean of n noisy samples
            n = self.rng.standard_normal(6) * scale
            n[3:] *= 0.02
            measured = measured + n
        if self._state is None:
            self.reset(raw_mean)
        self._state = self._state + self.alpha * (measured - self._state)
        self._queue.append(self._state.copy())
        self._reported = self._queue.popleft()
        if self.noise > 0.0:
            self._noise_state = self._noise_state + self.alpha * (n - self._noise_state)
            self._noise_queue.append(self._noise_state.copy())
            self._noise_reported = self._noise_queue.popleft()
            self._recent_noise.append(self._noise_reported)

    def still_reading(self) -> np.ndarray:
        """The reading before tare as the mean of the last `STILL_CYCLES` cycles' would give it
        with the load still: the load as now, the noise averaged over those cycles. (A tare on
        the one reading kept that reading's noise as a bias on every later one: 1.5-2 N at 1.5
        N of noise, which fired the contact and cross-force guards in free air.) Exactly the
        reading when there is no noise."""
        if not self._recent_noise:
            return self._reported.copy()
        mean_noise = np.mean(np.array(self._recent_noise), axis=0)
        return self._reported - self._noise_reported + mean_noise

    def filtered(self) -> np.ndarray:
        """The delayed, filtered reading before tare (still with gravity of gripper and part)."""
        return self._reported.copy()

    def weight(self) -> np.ndarray:
        """The load's weight as this sensor measures it now: f = R^T (0, 0, g m), tau = c x f,
        times the gain."""
        f = self.rotation[2, :] * (self.gravity * self.load_mass)  # R^T @ (0, 0, g m)
        return self.gain * np.concatenate([f, np.cross(self.load_com, f)])

    def reading(self) -> np.ndarray:
        out = self._reported - self._tare + self.offset
        if self.gravity_model:
            out = out - (self.weight() - self._tare_weight)
        return out

    def tare(self) -> None:
        self._tare = self._reported.copy()
        self._tare_weight = self.weight() if self.gravity_model else np.zeros(6)
