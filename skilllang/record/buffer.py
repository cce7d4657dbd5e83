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


@dataclass
class StepColumns:
    """A practice step's buffered cycles as columns, ready to send."""

    practice: int
    layout: StepLayout
    time: np.ndarray  # (n,) s within the step
    phase_index: np.ndarray  # (n,) int
    arms: np.ndarray  # (n, ARM_WIDTH * n_arms)
    wrist_angle: np.ndarray  # (n, n_arms)
    pose_rows: np.ndarray  # (m,) the cycles whose body poses were kept
    poses: np.ndarray  # (m, POSE_WIDTH * n_bodies)
    phase_changes: list[tuple[int, int, str]]  # (row, phase index, phase name)
    outputs: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]  # (arm, ctrl) -> (rows, values)

    def arm_block(self, arm_index: int) -> np.ndarray:
        o = ARM_WIDTH * arm_index
        return self.arms[:, o : o + ARM_WIDTH]

    def body_block(self, body_index: int) -> np.ndarray:
        o = POSE_WIDTH * body_index
        return self.poses[:, o : o + POSE_WIDTH]


class StepBuffer:
    """Rows of one practice step; `append` copies the frame's arrays into preallocated rows.

    Body poses are kept every `pose_every`-th cycle of the step (1 = every cycle): they are
    most of the per-cycle cost and the 3D view needs no more than the viewer's frame rate.
    """

    def __init__(self, practice: int, first: CycleFrame, pose_every: int = 1) -> None:
        if pose_every < 1:
            raise ValueError(f"pose_every must be a positive number of cycles, got {pose_every}")
        self.practice = practice
        self.pose_every = pose_every
        self.layout = StepLayout(arms=tuple(first.arms), bodies=tuple(first.poses))
        n_arms, n_bodies = len(self.layout.arms), len(self.layout.bodies)
        self._arms = np.empty((_INITIAL_ROWS, ARM_WIDTH * n_arms))
        self._meta = np.empty((_INITIAL_ROWS, 2 + n_arms))  # time, phase index, wrist angles
        self._poses = np.empty((_INITIAL_ROWS // pose_every + 1, POSE_WIDTH * n_bodies))
        self._n = 0
        self._m = 0  # pose rows
        self._last_phase: int | None = None
        self._phase_changes: list[tuple[int, int, str]] = []
        self._outputs: dict[tuple[str, str], tuple[list[int], list[float]]] = {}

    def __len__(self) -> int:
        return self._n

    def append(self, frame: CycleFrame) -> None:
        i = self._n
        layout = self.layout
        if len(frame.arms) != len(layout.arms) or len(frame.poses) != len(layout.bodies):
            raise ValueError(
                f"cycle at t={frame.time:.3f} s of practice step {frame.practice} names other "
                f"arms or bodies than the step's first frame (arms {layout.arms}, "
                f"{len(layout.bodies)} bodies)"
            )
        if i == self._arms.shape[0]:
            self._arms = _grown(self._arms)
            self._meta = _grown(self._meta)
        keep_pose = i % self.pose_every == 0
        if keep_pose and self._m == self._poses.shape[0]:
            self._poses = _grown(self._poses)
        # Copy (not keep references): the caller may reuse its arrays in place next cycle.
        meta = self._meta[i]
        meta[0] = frame.time
        meta[1] = frame.phase_index
        arm_parts: list[np.ndarray] = []
        try:
            for k, arm in enumerate(layout.arms):
                a = frame.arms[arm]
                arm_parts += (a.wrench, a.desired, a.error, a.tool_position)
                meta[2 + k] = a.wrist_angle
            pose_parts: list[np.ndarray] = []
            if keep_pose:
                for name in layout.bodies:
                    p = frame.poses[name]
                    pose_parts += (p.position, p.quaternion)
        except KeyError as missing:
            raise ValueError(
                f"cycle at t={frame.time:.3f} s of practice step {frame.practice} lacks "
                f"{missing.args[0]!r}; every frame of a step must name the same arms and bodies "
                f"as its first (arms {layout.arms}, {len(layout.bodies)} bodies)"
            ) from None
        try:
            if arm_parts:
                np.concatenate(arm_parts, out=self._arms[i])
            if keep_pose and pose_parts:
                np.concatenate(pose_parts, out=self._poses[self._m])
        except ValueError as bad:
            raise ValueError(
                f"cycle at t={frame.time:.3f} s: wrench/desired/error must be (6,), "
                f"tool_position and pose positions (3,), quaternions (4,): {bad}"
            ) from None
        # Only after the row is complete, so a rejected frame leaves no samples behind.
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
        if keep_pose:
            self._m += 1
        self._n = i + 1

    def columns(self) -> StepColumns:
        n, m = self._n, self._m
        meta = self._meta[:n]
        return StepColumns(
            practice=self.practice,
            layout=self.layout,
            time=meta[:, 0].copy(),
            phase_index=meta[:, 1].astype(np.int64),
            arms=self._arms[:n],
            wrist_angle=meta[:, 2:],
            pose_rows=np.arange(m, dtype=np.int64) * self.pose_every,
            poses=self._poses[:m],
            phase_changes=list(self._phase_changes),
            outputs={
                key: (np.asarray(rows, dtype=np.int64), np.asarray(vals, dtype=np.float64))
                for key, (rows, vals) in self._outputs.items()
            },
        )


def _grown(a: np.ndarray) -> np.ndarray:
    """Double the rows (amortised O(1) appends); the new rows are uninitialised."""
    return np.concatenate([a, np.empty_like(a)])
