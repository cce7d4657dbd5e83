"""One simulated arm: joint PD with gravity feed-forward, per-cycle IK, wrist sensor sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from skilllang.cell.api import ArmState
from skilllang.cell.description import ArmMount, CellDescription
from skilllang.cell.frames import quat_to_matrix
from skilllang.cell.kinematics import TOLERANCE, Chain, forward, solve_ik
from skilllang.cell.sensor import WristSensor, lowpass_alpha

FINGER_OPEN = 0.03  # m per finger (URDF limit)
EXACT_HOLD_FORCE = 1e4  # N*m: the "exact tracking" mode pins the joints to their targets
GRAVITY_EVERY = 4  # control cycles between two evaluations of the gravity feed-forward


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
    payload_mass: float = 0.0  # kg the controller compensates at the tool (the held part)
    payload_com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # tool frame, m
    _samples: list = field(default_factory=list)
    # The joint states read with the last sample (after the last physics step): the next
    # physics step's PD needs exactly these, so they are not read twice. None: read afresh.
    _states: tuple | None = None
    _pd_target: list = field(default_factory=lambda: [0.0] * 6)
    _pd_velocity: list = field(default_factory=lambda: [0.0] * 6)
    _pd_feedforward: list = field(default_factory=lambda: [0.0] * 6)
    _pd_active: bool = False
    _vibration_time: float = 0.0  # s, the time of the physics step the vibration was last at
    _gravity: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _gravity_age: int = 0
    _solved_for: tuple[bytes, bytes] | None = None
    _finger_sent: float | None = None  # the finger target last sent to the motors
    _cache: dict = field(default_factory=dict)

    def load(self) -> None:
        c = self.client
        quat = pb.getQuaternionFromEuler(self.mount.base_rpy)
        # The URDF's inertias include the reflected motor inertia; PyBullet would otherwise
        # compute them from the collision boxes.
        self.body = pb.loadURDF(str(self.desc.urdf), self.mount.base_position, quat,
                                useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                physicsClientId=c)
        idx = _indices(c, self.body)
        self.joints = [idx[f"joint{i}"] for i in range(1, 7)]
        self.fingers = [idx["finger_left_joint"], idx["finger_right_joint"]]
        self.movable = self.joints + self.fingers  # the order of IK / inverse-dynamics vectors
        self.sensor_joint = idx["ft_sensor"]
        self._read = [*self.joints, self.sensor_joint]  # one query per physics step: PD + sensor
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
        self.base_rotation = quat_to_matrix(quat)
        for j in range(pb.getNumJoints(self.body, physicsClientId=c)):
            pb.setJointMotorControl2(self.body, j, pb.VELOCITY_CONTROL, force=0,
                                     physicsClientId=c)
        pb.enableJointForceTorqueSensor(self.body, self.sensor_joint, True, physicsClientId=c)
        self.chain = self._extract_chain()
        self.kp = np.array(self.desc.control.position_gains)
        self._kp = list(self.desc.control.position_gains)
        self.kd = list(self.desc.control.velocity_gains)
        self.max_torque = list(self.desc.control.max_torques)

    # --- kinematics -------------------------------------------------------------------------

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        c = self.client
        if link < 0:
            pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
            info = pb.getDynamicsInfo(self.body, -1, physicsClientId=c)
            inv = pb.invertTransform(info[3], info[4])
            pos, orn = pb.multiplyTransforms(pos, orn, inv[0], inv[1])
        else:
            ls = pb.getLinkState(self.body, link, computeForwardKinematics=True,
                                 physicsClientId=c)
            pos, orn = ls[4], ls[5]
        return np.array(pos), quat_to_matrix(orn)

    def _extract_chain(self) -> Chain:
        """The arm's constant transforms, read from PyBullet at q = 0 (URDF joint axes are z)."""
        for j in self.joints:
            axis = pb.getJointInfo(self.body, j, physicsClientId=self.client)[13]
            if tuple(round(a, 9) for a in axis) != (0.0, 0.0, 1.0):
                raise ValueError(f"{self.desc.urdf}: joint {j} must turn about its local z")
        self.set_configuration(np.zeros(6))
        frames = [self._link_frame(-1)] + [self._link_frame(j) for j in self.joints]
        tool = self._link_frame(self.tool_link)
        off_r, off_p = [], []
        for (p0, r0), (p1, r1) in zip(frames[:-1], frames[1:], strict=True):
            off_r.append(r0.T @ r1)
            off_p.append(r0.T @ (p1 - p0))
        p6, r6 = frames[-1]
        return Chain(frames[0][1], frames[0][0], np.array(off_r), np.array(off_p),
                     r6.T @ tool[1], r6.T @ (tool[0] - p6))

    def _joint_states(self) -> tuple:
        """(position, velocity, reaction, torque) of the six joints, now."""
        if self._states is None:
            return tuple(pb.getJointStates(self.body, self.joints, physicsClientId=self.client))
        return self._states[:6]

    def joint_positions(self) -> np.ndarray:
        return np.array([s[0] for s in self._joint_states()])

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        ls = pb.getLinkState(self.body, self.tool_link, computeForwardKinematics=True,
                             physicsClientId=self.client)
        return np.array(ls[4]), quat_to_matrix(ls[5])

    def set_configuration(self, q: np.ndarray, finger: float | None = None) -> None:
        self._states = None  # the joints jump: the states read before are stale
        for j, v in zip(self.joints, q, strict=True):
            pb.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.client)
        if finger is not None:
            for j in self.fingers:
                pb.resetJointState(self.body, j, finger, 0.0, physicsClientId=self.client)

    def place(self, position: np.ndarray, rotation: np.ndarray, q_seed: np.ndarray) -> float:
        """Put the arm exactly (kinematically) at a tool pose; returns the IK residual."""
        q, err = solve_ik(self.chain, position, rotation, q_seed, iterations=60)
        self.set_configuration(q, self.finger_target)
        self.command_position, self.command_rotation = position.copy(), rotation.copy()
        self.last_target = q.copy()
        self._solved_for = None
        return err

    # --- control ----------------------------------------------------------------------------

    def apply_control(self, t: float) -> None:
        """Once per cycle: IK for the commanded pose, then joint targets for the PD motors."""
        c, body = self.client, self.body
        # Warm start from the last cycle's solution: the target moved by well under a mm. An
        # arm whose command did not change keeps its solution (a holding hand costs nothing).
        key = (self.command_position.tobytes(), self.command_rotation.tobytes())
        if key == self._solved_for and not self.exact:
            q_t = self.last_target.copy()
        else:
            q_t, err = solve_ik(self.chain, self.command_position, self.command_rotation,
                                self.last_target, iterations=self.desc.control.ik_iterations,
                                verify=self.exact)
            # A solve that started within the tolerance took no step and returned its start:
            # the next one, from there to the same pose, would too (a held hand's target
            # rests a few nm off its pose, under the tolerance). Else solve again.
            self._solved_for = key if err < TOLERANCE else None
        # A controller never drives a joint into its hard stop: it clamps the targets to the
        # range and the commanded pose saturates there (so it cannot wind up past a limit).
        q_c = np.minimum(np.maximum(q_t, self.lower), self.upper)  # = np.clip, cheaper
        if (q_c != q_t).any():
            p_c, r_c, _, _ = forward(self.chain, q_c)
            self.command_position, self.command_rotation = p_c, r_c
        q_t = q_c
        self.last_target = q_t
        if self.exact:
            # Kinematic mode: the joints are put on their targets and pinned there.
            self._pd_active = False
            self.set_configuration(q_t)
            pb.setJointMotorControlArray(body, self.joints, pb.POSITION_CONTROL,
                                         targetPositions=q_t.tolist(),
                                         forces=[EXACT_HOLD_FORCE] * 6, physicsClientId=c)
        else:
            target = q_t + self.joint_offsets
            # the vibration is added in every physics step (torque_step): sampled once per
            # cycle, any multiple of the 50 Hz control rate was a constant offset
            self._vibration_time = t
            tau = np.zeros(6)
            if self.gravity_compensation:
                # The configuration changes little in a few cycles: the torques are reused.
                if self._gravity_age % GRAVITY_EVERY == 0 or not self._pd_active:
                    self._gravity = self._gravity_torques()
                self._gravity_age += 1
                tau = self._gravity
            # The joint target ramps from where it is to the new one over the cycle, with that
            # ramp's velocity fed forward (the interpolator of a robot controller).
            if not self._pd_active:
                self._pd_target = target.tolist()
            self._pd_velocity = ((target - np.array(self._pd_target))
                                 / self.desc.control_period).tolist()
            self._pd_feedforward = tau.tolist()
            self._pd_active = True
        # The finger motors keep their settings: they are sent again only when they change.
        if self._finger_sent != self.finger_target:
            pb.setJointMotorControlArray(body, self.fingers, pb.POSITION_CONTROL,
                                         targetPositions=[self.finger_target] * 2,
                                         forces=[self.desc.control.finger_force] * 2,
                                         physicsClientId=c)
            self._finger_sent = self.finger_target

    def _gravity_torques(self) -> np.ndarray:
        """Joint torques holding the arm and its payload against gravity, now."""
        c, body = self.client, self.body
        states = pb.getJointStates(body, self.movable, physicsClientId=c)
        q_all = [s[0] for s in states]
        zero = [0.0] * len(q_all)
        tau = self.gravity_sign * np.array(pb.calculateInverseDynamics(
            body, q_all, zero, zero, physicsClientId=c)[:6])
        if self.payload_mass > 0.0:
            # The held part's weight at its centre of mass; PyBullet's Jacobian is in the base
            # frame, so gravity is rotated into it.
            jac = np.array(pb.calculateJacobian(
                body, self.tool_link, self.payload_com.tolist(), q_all, zero, zero,
                physicsClientId=c)[0])[:, :6]
            weight = self.base_rotation.T @ np.array(
                [0.0, 0.0, self.desc.gravity * self.payload_mass])
            tau = tau - jac.T @ weight
        return tau

    def torque_step(self) -> None:
        """Every physics step: the joint PD torque, tau = kp (q* - q) + kd (v* - v) + gravity,
        clipped to the motor limits (explicit; plain floats, as this runs 250 times a second)."""
        if self.exact or not self._pd_active:
            return
        dt = self.desc.physics_dt
        states = self._joint_states()
        tau, target = [], []
        vibration = self._vibration() if self.vibration_amplitude > 0.0 else None
        for j, (s, qt, vt, ff, kp, kd, lim) in enumerate(zip(
                states, self._pd_target, self._pd_velocity, self._pd_feedforward, self._kp,
                self.kd, self.max_torque, strict=True)):
            qt += vt * dt
            target.append(qt)
            if vibration is not None:
                t = kp * (qt + vibration[0][j] - s[0]) + kd * (vt + vibration[1][j] - s[1]) + ff
            else:
                t = kp * (qt - s[0]) + kd * (vt - s[1]) + ff
            tau.append(lim if t > lim else -lim if t < -lim else t)
        self._pd_target = target
        pb.setJointMotorControlArray(self.body, self.joints, pb.TORQUE_CONTROL, forces=tau,
                                     physicsClientId=self.client)

    def _vibration(self) -> tuple[list[float], list[float]]:
        """The joint-target vibration at the end of this physics step: offsets (rad) and
        their rates (rad/s), the sinusoid sampled at the physics rate."""
        self._vibration_time += self.desc.physics_dt
        w = 2.0 * math.pi * self.vibration_hz
        a, t = self.vibration_amplitude, self._vibration_time
        angles = [w * t + float(p) for p in self.vibration_phase]
        return [a * math.sin(x) for x in angles], [a * w * math.cos(x) for x in angles]

    def sample(self) -> None:
        """Every physics step, after it: keep the F/T joint's reaction (force the arm exerts on
        the gripper side, in the sensor frame), read with the joint states the next step's PD
        and `refresh` use (nothing moves the joints in between but `set_configuration`)."""
        self._states = states = tuple(
            pb.getJointStates(self.body, self._read, physicsClientId=self.client))
        self._samples.append(states[6][2])

    def raw_wrench(self) -> np.ndarray:
        """Mean load on the gripper side over the cycle's samples: minus the joint reaction."""
        if not self._samples:
            r = pb.getJointState(self.body, self.sensor_joint, physicsClientId=self.client)[2]
            return -np.array(r, dtype=float)
        n = len(self._samples)
        out = np.array([-sum(col) / n for col in zip(*self._samples, strict=True)])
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
        if self.sensor is not None:
            self.sensor.rotation = self._cache["tool_rotation"]  # its axes are the tool's

    def update_sensor_load(self) -> None:
        """Tell the sensor's gravity model what hangs below it, in the sensor frame (origin at
        the sensor joint, axes = tool axes): the gripper's links and the payload."""
        assert self.sensor is not None
        c = self.client
        links = self.gripper_links
        states = pb.getLinkStates(self.body, [self.sensor_joint, *links],
                                  computeForwardKinematics=True, physicsClientId=c)
        origin, rot = np.array(states[0][4]), quat_to_matrix(states[0][5])
        masses = [pb.getDynamicsInfo(self.body, j, physicsClientId=c)[0] for j in links]
        moment = sum((m * np.array(st[0]) for m, st in zip(masses, states[1:], strict=True)),
                     np.zeros(3))
        mass = float(sum(masses))
        if self.payload_mass > 0.0:
            tcp, tool_rot = self.tool_pose()
            moment = moment + self.payload_mass * (tcp + tool_rot @ self.payload_com)
            mass += self.payload_mass
        self.sensor.load_mass = mass
        self.sensor.load_com = rot.T @ (moment / mass - origin)
        self.sensor.rotation = rot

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
            delay=self.desc.delay_cycles, gain=gain, noise=noise, offset=offset.copy(), rng=rng,
            gravity=self.desc.gravity)
