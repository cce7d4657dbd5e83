"""The Cell interface: what the interpreter may ask of a two-arm cell (knows nothing of skills).

All quantities are SI (m, rad, N, N*m, s). Frames: "base" is the world frame of the cell; each
arm's "tool" frame has its origin at the tool centre point between the fingers and axes
X, Y, Z = N (normal), O (orientation), A (approach, pointing out of the gripper towards the
part). The wrist force/torque sensor reads in a frame parallel to the tool frame.

Sign convention (tested in tests/test_cell_*.py): the wrench is the load the environment exerts
on the tool, expressed in the sensor frame. Moving the tool further along +Z (approach) into a
rigid surface makes the measured Z force more NEGATIVE (a contact force of -5 N means pushing
with 5 N). So a positive correction along an axis lowers the force along it, and the learning
rules with sign +1, Delta d = +eps * (F - F_d) * N(x(t-1)), reduce the error. The same holds for
rotation: turning the tool about +Z against a resisting thread makes the torque about Z more
negative. Clockwise, as seen looking along the approach axis from the hand towards the part,
is a positive rotation about tool +Z (`CLOCKWISE`); a right-hand thread screws in clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

# Right-hand rule with +Z pointing away from the viewer: clockwise is positive about approach.
CLOCKWISE: float = +1.0


@dataclass(frozen=True)
class SafetyLimits:
    max_force: float  # N, per sensor, norm of the force
    max_torque: float  # N*m, per sensor, norm of the torque
    max_tool_speed: float = math.inf  # m/s, norm of a commanded tool translation per cycle
    max_tool_turn_speed: float = math.inf  # rad/s, norm of a commanded tool rotation per cycle


@dataclass(frozen=True)
class Scenario:
    """A scene and its uncertainties; each value is the mean of a draw made from the seed."""

    name: str
    task: str  # "screw" | "screw_both" | "transport" | "grind" | "hole_search" | "slot"
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ArmState:
    """One arm at the end of the last control cycle."""

    wrench: np.ndarray  # (6,) fx fy fz tx ty tz in the sensor frame, filtered and tared
    tool_position: np.ndarray  # (3,) base frame
    tool_rotation: np.ndarray  # (3, 3) tool axes as columns, base frame
    shoulder_wrist_distance: float
    wrist_angle: float  # last joint, rad
    wrist_limits: tuple[float, float]
    gripper_closed: bool
    holding: bool  # the gripper holds its part (False once the grasp has broken)


@dataclass(frozen=True)
class BodyPose:
    """Pose of one rigid link or part, for drawing (position and quaternion x, y, z, w)."""

    position: np.ndarray
    quaternion: np.ndarray


@dataclass(frozen=True)
class VisualShape:
    """How to draw one link or part: "box" (half extents), "cylinder" (radius, length),
    "sphere" (radius) or "mesh" (vertices, triangle indices), in the body's frame."""

    name: str  # entity-like path of the body, e.g. "bolt_hand/link3", "parts/bolt"
    kind: str
    size: tuple[float, ...]
    color: tuple[int, int, int]
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # visual origin in body frame
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


class Cell(Protocol):
    """A simulated (or real) two-arm cell, stepped one control cycle at a time."""

    control_period: float  # s, 0.02
    safety: SafetyLimits
    arms: tuple[str, ...]  # ("bolt_hand", "nut_hand")

    def reset(self, scenario: Scenario, seed: int) -> None:
        """Build the scene, draw the uncertainties from `seed`, grasp the parts, tare sensors."""

    def state(self, arm: str) -> ArmState: ...

    def command(
        self,
        arm: str,
        translation: np.ndarray,
        rotation: np.ndarray,
        frame: str = "tool",
    ) -> None:
        """Add an increment to the arm's commanded tool pose for the next cycle.

        translation (3,) m; rotation (3,) rad, applied as Rot(z) Rot(y) Rot(x) in `frame`.
        Several calls in one cycle add up (nominal motion plus controller corrections)."""

    def open_gripper(self, arm: str) -> None: ...

    def close_gripper(self, arm: str) -> None:
        """Close; if the part is between the fingers, re-create the grasp at its current pose."""

    def tare(self, arm: str) -> None:
        """Zero the arm's sensor with its current load (gripper and held part)."""

    def step(self) -> None:
        """Advance one control cycle (several physics steps), then read the sensors."""

    def stop(self) -> None:
        """Freeze the commanded poses where the arms are now (used on abort)."""

    def time(self) -> float:
        """Simulated time since reset, s."""

    def visual_shapes(self) -> list[VisualShape]: ...

    def body_poses(self) -> dict[str, BodyPose]:
        """Current pose of every shape named by `visual_shapes`, keyed by that name."""

    def diagnostics(self) -> dict[str, float]:
        """Ground truth for recordings and tests only (never for control): e.g. thread state,
        bolt depth, turns, internal force of a closed chain. Keys are documented per cell."""

    def physics_steps(self) -> int:
        """Physics steps taken since reset (benchmarks compare against a bare loop)."""

    def close(self) -> None: ...
