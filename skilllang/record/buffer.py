"""Per-practice-step column buffers: one cheap row write per control cycle, columns at flush."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skilllang.record.frames import CycleFrame

# Per arm and row: wrench (6), desired (6), error (6), tool position (3).
ARM_WIDTH = 21
POSE_WIDTH = 7  # position (3), quaternion x y z w (4)
_INITIAL_ROWS = 1024


@dataclass(frozen=True)
class StepLayout:
    """Which arms and bodies a practice step's rows hold, fixed by its first frame."""

    arms: tuple[str, ...]
    bodies: tuple[str, ...]

    @property
    def width(self) -> int:
        return ARM_WIDTH * len(self.arms) + POSE_WIDTH * len(self.bodies)

    def arm_offset(self, arm_index: int) -> int:
        return ARM_WIDTH * arm_index

    def body_offset(self, body_index: int) -> int:
        return ARM_WIDTH * len(self.arms) + POSE_WIDTH * body_index


@dataclass
class StepColumns:
    """A practice step's buffered cycles as columns, ready to send."""

    practice: int
    layout: StepLayout
    time: np.ndarray  # (n,) s within the step
    phase_index: np.ndarray  # (n,) int
    data: np.ndarray  # (n, layout.width)
    wrist_angle: np.ndarray  # (n, n_arms)
    phase_changes: list[tuple[int, int, str]]  # (row, phase index, phase name)
    outputs: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]  # (arm, ctrl) -> (rows, values)

    def arm_block(self, arm_index: int) -> np.ndarray:
        o = self.layout.arm_offset(arm_index)
        return self.data[:, o : o + ARM_WIDTH]

    def body_block(self, body_index: int) -> np.ndarray:
        o = self.layout.body_offset(body_index)
        return self.data[:, o : o + POSE_WIDTH]


class StepBuffer:
    """Rows of one practice step; `append` copies the frame's arrays into a preallocated row."""

    def __init__(self, practice: int, first: CycleFrame) -> None:
        self.practice = practice
        self.layout = StepLayout(arms=tuple(first.arms), bodies=tuple(first.poses))
        n_arms = len(self.layout.arms)
        self._data = np.empty((_INITIAL_ROWS, self.layout.width))
        self._meta = np.empty((_INITIAL_ROWS, 2 + n_arms))  # time, phase index, wrist angles
        self._n = 0
        self._last_phase: int | None = None
        self._phase_changes: list[tuple[int, int, str]] = []
        self._outputs: dict[tuple[str, str], tuple[list[int], list[float]]] = {}

    def __len__(self) -> int:
        return self._n

    def append(self, frame: CycleFrame) -> None:
        i = self._n
        if i == self._data.shape[0]:
            self._grow()
        layout = self.layout
        if len(frame.arms) != len(layout.arms) or len(frame.poses) != len(layout.bodies):
            raise ValueError(
                f"cycle at t={frame.time:.3f} s of practice step {frame.practice} names other "
                f"arms or bodies than the step's first frame (arms {layout.arms}, "
                f"{len(layout.bodies)} bodies)"
            )
        # Copy (not keep references): the caller may reuse its arrays in place next cycle.
        parts: list[np.ndarray] = []
        meta = self._meta[i]
        meta[0] = frame.time
        meta[1] = frame.phase_index
        try:
            for k, arm in enumerate(layout.arms):
                a = frame.arms[arm]
                parts += (a.wrench, a.desired, a.error, a.tool_position)
                meta[2 + k] = a.wrist_angle
            for name in layout.bodies:
                p = frame.poses[name]
                parts += (p.position, p.quaternion)
        except KeyError as missing:
            raise ValueError(
                f"cycle at t={frame.time:.3f} s of practice step {frame.practice} lacks "
                f"{missing.args[0]!r}; every frame of a step must name the same arms and bodies "
                f"as its first (arms {layout.arms}, {len(layout.bodies)} bodies)"
            ) from None
        try:
            np.concatenate(parts, out=self._data[i])
        except ValueError as bad:
            raise ValueError(
                f"cycle at t={frame.time:.3f} s: wrench/desired/error must be (6,), "
                f"tool_position and pose positions (3,), quaternions (4,): {bad}"
            ) from None
        # Only after the row is complete, so a rejected frame leaves no output samples behind.
        for arm in layout.arms:
            for name, value in frame.arms[arm].outputs.items():
                series = self._outputs.get((arm, name))
                if series is None:
                    series = self._outputs[(arm, name)] = ([], [])
                series[0].append(i)
                series[1].append(value)
        if frame.phase_index != self._last_phase:
            self._last_phase = frame.phase_index
            self._phase_changes.append((i, frame.phase_index, frame.phase))
        self._n = i + 1

    def _grow(self) -> None:
        self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._meta = np.concatenate([self._meta, np.empty_like(self._meta)])

    def columns(self) -> StepColumns:
        n = self._n
        meta = self._meta[:n]
        return StepColumns(
            practice=self.practice,
            layout=self.layout,
            time=meta[:, 0].copy(),
            phase_index=meta[:, 1].astype(np.int64),
            data=self._data[:n],
            wrist_angle=meta[:, 2:],
            phase_changes=list(self._phase_changes),
            outputs={
                key: (np.asarray(rows, dtype=np.int64), np.asarray(vals, dtype=np.float64))
                for key, (rows, vals) in self._outputs.items()
            },
        )
