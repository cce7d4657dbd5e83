"""One simulated arm: joint PD with gravity feed-forward, per-cycle IK, wrist sensor sampling."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from skilllang.cell.api import ArmState
from skilllang.cell.description import ArmMount, CellDescription
from skilllang.cell.frames import matrix_to_quat, quat_to_matrix
from skilllang.cell.sensor import WristSensor, lowpass_alpha

FINGER_OPEN = 0.03  # m per finger (URDF limit)
EXACT_HOLD_FORCE = 1e4  # N*m: the "exact tracking" mode pins the joints to their targets


def _indices(client: int, body: int) -> dict[str, int]:
    return {
        pb.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
        for j in range(pb.getNumJoints(body, physicsClientId=client))
    }


@dataclass
class SimArm:
    """An arm loaded in a PyBullet client, with its commanded tool pose and wrist sensor."""

    client: int
    mount: ArmMount
    desc: CellDescription
    body: int = -1
    sensor: WristSensor | None = None
    command_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    command_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    finger_target: float = FINGER_OPEN
    gripper_closed: bool = False
    joint_offsets: np.ndarray = field(default_factory=lambda: np.zeros(6))
    vibration_amplitude: float = 0.0
    vibration_hz: float = 0.0
    vibration_phase: np.ndarray = field(default_factory=lambda: np.zeros(6))
    exact: bool = False
    gravity_compensation: bool = True
    last_target: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _samples: list = field(default_factory=list)
    _cache: dict = field(default_factory=dict)

    def load(self) -> None:
        c = self.client
        quat = pb.getQuaternionFromEuler(self.mount.base_rpy)
        self.body = pb.loadURDF(str(self.desc.urdf), self.mount.base_position, quat,
                                useFixedBase=True, physicsClientId=c)
        idx = _indices(c, self.body)
        self.joints = [idx[f"joint{i}"] for i in range(1, 7)]
        self.fingers = [idx["finger_left_joint"], idx["finger_right_joint"]]
        self.movable = self.joints + self.fingers  # the order of IK / inverse-dynamics vectors
        self.sensor_joint = idx["ft_sensor"]
        self.tool_link = idx["tcp"]
        self.shoulder_link, self.wrist_link = idx["joint2"], idx["joint5"]
        self.gripper_links = [idx["ft_sensor"], *self.fingers, idx["tcp"]]
        info = [pb.getJointInfo(self.body, j, physicsClientId=c) for j in self.joints]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        # Gravity feed-forward from inverse dynamics assumes gravity along the base's +z, which
        # holds for a mount rolled by pi (hanging face-down): the torques then change sign.
        roll = self.mount.base_rpy
        self.gravity_sign = -1.0 if abs(abs(roll[0]) - np.pi) < 1e-6 and roll[1] == 0 else 1.0
        for j in range(pb.getNumJoints(self.body, physicsClientId=c)):
            pb.setJointMotorControl2(self.body, j, pb.VELOCITY_CONTROL, force=0,
                                     physicsClientId=c)
        pb.enableJointForceTorqueSensor(self.body, self.sensor_joint, True, physicsClientId=c)
        self.kp = np.array(self.desc.control.position_gains)
        self.kd = list(self.desc.control.velocity_gains)
        self.max_torque = list(self.desc.control.max_torques)

    # --- kinematics -------------------------------------------------------------------------

    def joint_positions(self) -> np.ndarray:
        states = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        ls = pb.getLinkState(self.body, self.tool_link, computeForwardKinematics=True,
                             physicsClientId=self.client)
        return np.array(ls[4]), quat_to_matrix(ls[5])

    def set_configuration(self, q: np.ndarray, finger: float | None = None) -> None:
        for j, v in zip(self.joints, q, strict=True):
            pb.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.client)
        if finger is not None:
            for j in self.fingers:
                pb.resetJointState(self.body, j, finger, 0.0, physicsClientId=self.client)

    def ik(self, position: np.ndarray, rotation: np.ndarray, iterations: int) -> np.ndarray:
        """IK from the arm's current joint state (the solver's seed) to a tool pose."""
        sol = pb.calculateInverseKinematics(
            self.body, self.tool_link, position.tolist(), matrix_to_quat(rotation).tolist(),
            maxNumIterations=iterations, residualThreshold=1e-9, physicsClientId=self.client)
        return np.array(sol[:6])

    def place(self, position: np.ndarray, rotation: np.ndarray, q_seed: np.ndarray) -> float:
        """Put the arm exactly (kinematically) at a tool pose; returns the residual in m."""
        q = np.asarray(q_seed, dtype=float)
        self.set_configuration(q, self.finger_target)
        for _ in range(30):
            q = self.ik(position, rotation, 50)
            self.set_configuration(q)
        self.command_position, self.command_rotation = position.copy(), rotation.copy()
        self.last_target = q.copy()
        return float(np.linalg.norm(self.tool_pose()[0] - position))

    # --- control ----------------------------------------------------------------------------

    def apply_control(self, t: float) -> None:
        """Once per cycle: IK for the commanded pose, then joint targets for the PD motors."""
        c, body = self.client, self.body
        if self.exact:
            # Kinematic mode: start from the last exact target so the IK converges fully.
            self.set_configuration(self.last_target)
            for _ in range(4):
                q_t = self.ik(self.command_position, self.command_rotation, 30)
                self.set_configuration(q_t)
            self.last_target = q_t
            pb.setJointMotorControlArray(body, self.joints, pb.POSITION_CONTROL,
                                         targetPositions=q_t.tolist(),
                                         forces=[EXACT_HOLD_FORCE] * 6, physicsClientId=c)
        else:
            q_t = self.ik(self.command_position, self.command_rotation,
                          self.desc.control.ik_iterations)
            self.last_target = q_t
            target = q_t + self.joint_offsets
            if self.vibration_amplitude > 0.0:
                target = target + self.vibration_amplitude * np.sin(
                    2.0 * np.pi * self.vibration_hz * t + self.vibration_phase)
            if self.gravity_compensation:
                states = pb.getJointStates(body, self.movable, physicsClientId=c)
                q_all = [s[0] for s in states]
                zero = [0.0] * len(q_all)
                tau_g = np.array(pb.calculateInverseDynamics(body, q_all, zero, zero,
                                                             physicsClientId=c)[:6])
                # The explicit PD torque is kp (target - q): shifting the target by tau_g / kp
                # feeds gravity forward without a per-physics-step Python call.
                target = target + self.gravity_sign * tau_g / self.kp
            pb.setJointMotorControlArray(
                body, self.joints, pb.PD_CONTROL, targetPositions=target.tolist(),
                targetVelocities=[0.0] * 6, positionGains=self.kp.tolist(),
                velocityGains=self.kd, forces=self.max_torque, physicsClientId=c)
        pb.setJointMotorControlArray(body, self.fingers, pb.POSITION_CONTROL,
                                     targetPositions=[self.finger_target] * 2,
                                     forces=[self.desc.control.finger_force] * 2,
                                     physicsClientId=c)

    def sample(self) -> None:
        """Every physics step: keep the F/T joint's reaction (force the arm exerts on the
        gripper side, in the sensor frame)."""
        self._samples.append(
            pb.getJointState(self.body, self.sensor_joint, physicsClientId=self.client)[2])

    def raw_wrench(self) -> np.ndarray:
        """Mean load on the gripper side over the cycle's samples: minus the joint reaction."""
        if not self._samples:
            r = pb.getJointState(self.body, self.sensor_joint, physicsClientId=self.client)[2]
            return -np.array(r, dtype=float)
        out = -np.mean(np.array(self._samples, dtype=float), axis=0)
        self._samples.clear()
        return out

    def end_cycle(self) -> None:
        n = max(len(self._samples), 1)
        raw = self.raw_wrench()
        assert self.sensor is not None
        self.sensor.update(raw, n)
        self._cache["raw"] = raw
        self.refresh()

    def refresh(self) -> None:
        """Cache the kinematic state reported by `state()` (one batched query per cycle)."""
        c = self.client
        links = pb.getLinkStates(self.body, [self.shoulder_link, self.wrist_link, self.tool_link],
                                 computeForwardKinematics=True, physicsClientId=c)
        q = self.joint_positions()
        self._cache.update(
            q=q,
            shoulder=np.array(links[0][4]),
            wrist=np.array(links[1][4]),
            tool_position=np.array(links[2][4]),
            tool_rotation=quat_to_matrix(links[2][5]),
        )

    def state(self, holding: bool) -> ArmState:
        k = self._cache
        assert self.sensor is not None
        return ArmState(
            wrench=self.sensor.reading(),
            tool_position=k["tool_position"].copy(),
            tool_rotation=k["tool_rotation"].copy(),
            shoulder_wrist_distance=float(np.linalg.norm(k["wrist"] - k["shoulder"])),
            wrist_angle=float(k["q"][5]),
            wrist_limits=(float(self.lower[5]), float(self.upper[5])),
            gripper_closed=self.gripper_closed,
            holding=holding,
        )

    def tracking_error(self) -> float:
        """Norm of the joint error against the last IK target, rad (ground truth)."""
        return float(np.linalg.norm(self._cache.get("q", self.last_target) - self.last_target))

    def make_sensor(self, gain: float, noise: float, offset: np.ndarray,
                    rng: np.random.Generator) -> None:
        self.sensor = WristSensor(
            alpha=lowpass_alpha(self.desc.control_period, self.desc.filter_time_constant),
            delay=self.desc.delay_cycles, gain=gain, noise=noise, offset=offset.copy(), rng=rng)
