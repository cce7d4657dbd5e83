"""The data a run hands to the Recorder: one control cycle per arm and per cell, and surfaces."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skilllang.cell.api import BodyPose


@dataclass
class ArmFrame:
    """One arm in one control cycle, SI units, sensor/tool frame."""

    wrench: np.ndarray  # (6,) measured fx fy fz tx ty tz (filtered)
    desired: np.ndarray  # (6,) desired force/torque of the phase (0 where none)
    error: np.ndarray  # (6,) wrench - desired
    tool_position: np.ndarray  # (3,) base frame, m
    wrist_angle: float  # rad
    outputs: dict[str, float] = field(default_factory=dict)  # controller -> output (m|rad/cycle)


@dataclass
class CycleFrame:
    """The whole cell in one control cycle."""

    time: float  # simulated time in this practice step, s
    practice: int  # practice-step index (0-based)
    phase_index: int
    phase: str  # phase name
    arms: dict[str, ArmFrame]
    poses: dict[str, BodyPose]  # from Cell.body_poses()


@dataclass
class Surface:
    """A controller's output over a grid of two of its inputs, the others held fixed (Fig. 4b).

    A one-input controller gives a curve: y of one value (its name may be empty), z (1, nx).
    """

    controller: str
    x_name: str
    y_name: str
    x: np.ndarray  # (nx,)
    y: np.ndarray  # (ny,)
    z: np.ndarray  # (ny, nx) output at (x[j], y[i]) in z[i, j]
    unit: str

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=np.float64)
        y = np.asarray(self.y, dtype=np.float64)
        z = np.asarray(self.z, dtype=np.float64)
        if x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 1:
            raise ValueError(
                f"surface of {self.controller!r}: x must be a 1-D grid of at least 2 points and "
                f"y of at least 1 (1 = a one-input controller's curve), got shapes {x.shape} "
                f"and {y.shape}"
            )
        if np.any(np.diff(x) <= 0) or np.any(np.diff(y) <= 0):
            raise ValueError(f"surface of {self.controller!r}: x and y must be increasing")
        if z.shape != (y.size, x.size):
            raise ValueError(
                f"surface of {self.controller!r}: z must have shape (ny, nx) = "
                f"{(y.size, x.size)}, got {z.shape}"
            )
        self.x, self.y, self.z = x, y, z
