"""The inputs of one control cycle: what every SignalRef of a skill reads from the cell."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skilllang.cell.api import ArmState
from skilllang.compile.program import AXES, SignalRef

AXIS_INDEX: dict[str, int] = {a: i for i, a in enumerate(AXES)}


@dataclass(frozen=True)
class ArmReading:
    """One arm's signals in one cycle (SI, tool/sensor frame)."""

    state: ArmState
    desired: np.ndarray  # (6,) desired force x y z, torque x y z of the phase
    drift: np.ndarray  # (3,) accumulated translation corrections along tool x, y, z, m
    drift_rotation: float  # accumulated rotation correction about approach, rad
    travel: float  # distance travelled by the tool in this phase, m
    rotation: float  # wrist angle turned in this phase while holding, rad

    @property
    def error(self) -> np.ndarray:
        """Wrench minus the phase's desired wrench, (6,)."""
        return self.state.wrench - self.desired


def read_signal(ref: SignalRef, arms: dict[str, ArmReading], phase_time: float) -> float:
    """The value of one signal this cycle."""
    if ref.kind == "time":
        return phase_time
    if ref.arm is None or ref.arm not in arms:
        raise KeyError(f"signal {ref.label()} names no arm of this cell")
    r = arms[ref.arm]
    kind = ref.kind
    if kind == "distance":
        return r.state.shoulder_wrist_distance
    if kind == "wrist_angle":
        return r.state.wrist_angle
    if kind == "travel":
        return r.travel
    if kind == "rotation":
        return r.rotation
    i = AXIS_INDEX[ref.axis or "z"]
    if kind == "force":
        return float(r.state.wrench[i])
    if kind == "torque":
        return float(r.state.wrench[3 + i])
    if kind == "force_error":
        return float(r.state.wrench[i] - r.desired[i])
    if kind == "torque_error":
        return float(r.state.wrench[3 + i] - r.desired[3 + i])
    if kind == "drift":
        return float(r.drift[i])
    raise ValueError(f"unknown signal kind {kind!r}")


def desired_wrench(
    arm: str,
    force: dict[tuple[str, str], float],
    torque: dict[tuple[str, str], float],
) -> np.ndarray:
    """The phase's desired force and torque of one arm as a (6,) vector (absent = 0)."""
    out = np.zeros(6)
    for axis, i in AXIS_INDEX.items():
        out[i] = force.get((arm, axis), 0.0)
        out[3 + i] = torque.get((arm, axis), 0.0)
    return out


def non_finite(arms: dict[str, ArmReading]) -> str | None:
    """Name the first non-finite reading, or None when every value is finite."""
    for name, r in arms.items():
        if not np.all(np.isfinite(r.state.wrench)):
            return f"{name} wrench"
        if not np.all(np.isfinite(r.state.tool_position)):
            return f"{name} tool position"
        if not np.isfinite(r.state.wrist_angle):
            return f"{name} wrist angle"
    return None
