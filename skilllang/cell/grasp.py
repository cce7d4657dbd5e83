"""A grasp: a fixed constraint with a finite maximum force between a gripper and its part."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from skilllang.cell.frames import matrix_to_quat, quat_to_matrix, rotation_angle

LOST_DISTANCE = 0.003  # m: a part that drifted this far from its grasp pose has slipped out
LOST_ANGLE = np.radians(5.0)
_LOST_DISTANCE_SQ = LOST_DISTANCE**2
_LOST_COS = float(np.cos(LOST_ANGLE))


def relative_pose(
    p_a: np.ndarray, r_a: np.ndarray, p_b: np.ndarray, r_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of frame b in frame a."""
    return r_a.T @ (p_b - p_a), r_a.T @ r_b


@dataclass
class Grasp:
    """Holds `part` (a body's base) in the tool frame of an arm; slips above `max_force`."""

    client: int
    arm_body: int
    tool_link: int
    part: int
    max_force: float
    constraint: int | None = None
    rel_position: np.ndarray | None = None
    rel_rotation: np.ndarray | None = None
    lost: bool = False

    def _poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        c = self.client
        ls = pb.getLinkState(self.arm_body, self.tool_link, computeForwardKinematics=True,
                             physicsClientId=c)
        pp, pq = pb.getBasePositionAndOrientation(self.part, physicsClientId=c)
        # The tool link's centre of mass is its link frame (inertial origin at zero).
        return np.array(ls[0]), quat_to_matrix(ls[1]), np.array(pp), quat_to_matrix(pq)

    def part_in_tool(self) -> tuple[np.ndarray, np.ndarray]:
        """The part's (centre-of-mass) pose in the tool frame now."""
        return relative_pose(*self._poses())

    def attach(self) -> None:
        """Create the constraint at the part's current pose relative to the tool (regrasp)."""
        self.release()
        pos, rot = self.part_in_tool()
        self.constraint = pb.createConstraint(
            self.arm_body, self.tool_link, self.part, -1, pb.JOINT_FIXED, [0, 0, 0],
            pos.tolist(), [0, 0, 0], matrix_to_quat(rot).tolist(), [0, 0, 0, 1],
            physicsClientId=self.client)
        pb.changeConstraint(self.constraint, maxForce=self.max_force, physicsClientId=self.client)
        self.rel_position, self.rel_rotation = pos, rot
        self.lost = False

    def release(self) -> None:
        if self.constraint is not None:
            pb.removeConstraint(self.constraint, physicsClientId=self.client)
            self.constraint = None

    @property
    def holding(self) -> bool:
        return self.constraint is not None and not self.lost

    def drift(self, tool: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[float, float]:
        """Distance (m) and angle (rad) the part moved from its grasp pose in the tool frame."""
        if self.rel_position is None or self.rel_rotation is None:
            return 0.0, 0.0
        if tool is None:
            pos, rot = self.part_in_tool()
        else:
            pp, pq = pb.getBasePositionAndOrientation(self.part, physicsClientId=self.client)
            pos, rot = relative_pose(tool[0], tool[1], np.array(pp), quat_to_matrix(pq))
        return (float(np.linalg.norm(pos - self.rel_position)),
                rotation_angle(self.rel_rotation.T @ rot))

    def check(self, tool: tuple[np.ndarray, np.ndarray] | None = None) -> bool:
        """Mark the grasp lost (and drop the constraint) once the part has slipped; True if held.
        `tool`: the tool pose already read this cycle (saves a query)."""
        if self.constraint is None:
            return False
        if tool is None or self.rel_position is None or self.rel_rotation is None:
            d, a = self.drift(tool)
            held = d <= LOST_DISTANCE and a <= LOST_ANGLE
        else:
            held = self._within_limits(tool)
        if not held:  # also a NaN pose
            self.release()
            self.lost = True
        return self.holding

    def _within_limits(self, tool: tuple[np.ndarray, np.ndarray]) -> bool:
        """`drift` against the limits in plain floats (it runs every cycle for every grasp):
        the squared distance against the squared limit, and for the angle the rotation's trace
        against that of the limit angle (the angle grows as the trace falls)."""
        assert self.rel_position is not None and self.rel_rotation is not None
        (px, py, pz), (x, y, z, w) = pb.getBasePositionAndOrientation(
            self.part, physicsClientId=self.client)
        (tx, ty, tz), r = tool[0].tolist(), tool[1].tolist()
        dx, dy, dz = px - tx, py - ty, pz - tz
        e0, e1, e2 = self.rel_position.tolist()
        # the part's position in the tool frame (r^T d) minus the grasp's
        ex = r[0][0] * dx + r[1][0] * dy + r[2][0] * dz - e0
        ey = r[0][1] * dx + r[1][1] * dy + r[2][1] * dz - e1
        ez = r[0][2] * dx + r[1][2] * dy + r[2][2] * dz - e2
        # trace(rel^T r^T R_part) = sum over i, j of (r rel)_ij (R_part)_ij
        part = ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
                (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
                (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
        rel = self.rel_rotation.tolist()
        trace = 0.0
        for ri, pi in zip(r, part, strict=True):
            for j in range(3):
                trace += (ri[0] * rel[0][j] + ri[1] * rel[1][j] + ri[2] * rel[2][j]) * pi[j]
        # written so that NaN fails both tests
        return (ex * ex + ey * ey + ez * ez <= _LOST_DISTANCE_SQ
                and 0.5 * (trace - 1.0) >= _LOST_COS)
