"""PyBulletCell: the simulated two-arm cell of the papers, implementing skilllang.cell.api.Cell."""

from __future__ import annotations

import contextlib
import os
import socket
import sys
from pathlib import Path

import numpy as np
import pybullet as pb

from skilllang.cell.api import ArmState, BodyPose, Scenario, VisualShape
from skilllang.cell.arm import FINGER_OPEN, SimArm
from skilllang.cell.description import load_description
from skilllang.cell.frames import apply_increment, matrix_to_quat, quat_to_matrix
from skilllang.cell.grasp import Grasp
from skilllang.cell.parts import block_part_pose, bolt_part_pose
from skilllang.cell.scenario import draw_uncertainties, scenario_params
from skilllang.cell.scenes import BUILDERS, Scene

SETTLE_CYCLES = 15  # control cycles run inside reset before the sensors are tared
CAPTURE_MARGIN = 0.005  # m: the tool centre point may be this far outside a part to grasp it
# The view of the work area: the rendezvous point seen from the side of the two hanging arms
# (distance m, yaw and pitch deg, target m), for the GUI window and the recording's 3D view.
CAMERA = (0.9, 60.0, -25.0, (0.22, 0.0, 0.25))
THREAD_STATES = {"free": 0.0, "on_start": 1.0, "engaged": 2.0, "jammed": 3.0, "seated": 4.0}
_RGB = 255.0


def x_display_reachable(display: str, timeout: float = 1.0) -> bool:
    """Whether an X server listens at `display` ("[host]:N[.S]"): its Unix socket
    /tmp/.X11-unix/XN (abstract or on disk) for a local display, TCP port 6000 + N for a host."""
    host, _, rest = display.rpartition(":")
    number = rest.split(".", 1)[0]
    if not number.isdigit():
        return False
    if host in ("", "unix"):
        path = f"/tmp/.X11-unix/X{int(number)}"
        for address in ("\0" + path, path):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(timeout)
                try:
                    s.connect(address)
                    return True
                except OSError:
                    continue
        return False
    try:
        socket.create_connection((host, 6000 + int(number)), timeout=timeout).close()
        return True
    except OSError:
        return False


class PyBulletCell:
    """Two PUMA-260-like arms with wrist F/T sensors and parallel-jaw grippers in PyBullet.

    Headless by default (pybullet.DIRECT); gui=True opens the PyBullet window. Call `reset`
    before anything else. See docs/cell.md for frames, parameters and diagnostics keys."""

    arms: tuple[str, ...] = ("bolt_hand", "nut_hand")

    def __init__(self, description: Path | str | None = None, gui: bool = False) -> None:
        self.desc = load_description(Path(description) if description is not None else None)
        self.control_period = self.desc.control_period
        self.safety = self.desc.safety
        if gui and sys.platform.startswith("linux"):
            # PyBullet would print "cannot connect to X server" and end the process.
            display = os.environ.get("DISPLAY")
            if not display:
                raise RuntimeError("the PyBullet GUI needs a display (DISPLAY is not set); "
                                   "run headless instead")
            if not x_display_reachable(display):
                raise RuntimeError(f"the PyBullet GUI needs a display: no X server answers at "
                                   f"DISPLAY={display}; run headless instead")
        self.gui = gui
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not connect to PyBullet")
        if gui:  # the example browser's side panels (camera previews, sliders) hide the cell
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=self.client)
        self._arms: dict[str, SimArm] = {}
        self._grasps: dict[str, Grasp | None] = {}
        self._scene: Scene | None = None
        self._t = 0.0
        self._steps = 0
        self._link_shapes: list[tuple[VisualShape, int, int]] = []  # shape, body, link
        self._fixed_link_poses: dict[tuple[int, int], BodyPose] = {}
        self._moving_links: dict[int, list[int]] = {}  # body -> links drawn
        self._rest_force: dict[str, np.ndarray] = {}
        self._nonfinite = False
        self.scenario: Scenario | None = None
        self.seed = 0

    # --- set-up -----------------------------------------------------------------------------

    def reset(self, scenario: Scenario, seed: int) -> None:
        params = scenario_params(scenario)
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0.0, 0.0, self.desc.gravity, physicsClientId=c)
        pb.setTimeStep(self.desc.physics_dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSolverIterations=self.desc.solver_iterations,
                                     physicsClientId=c)
        unc = draw_uncertainties(scenario, seed, self.arms)
        noise_rngs = np.random.default_rng(unc.noise_seed).spawn(len(self.arms))
        self._arms = {}
        for mount, rng in zip(self.desc.arms, noise_rngs, strict=True):
            arm = SimArm(client=c, mount=mount, desc=self.desc)
            arm.load()
            arm.vibration_hz = unc.vibration_hz
            arm.vibration_phase = unc.vibration_phase[mount.name].copy()
            arm.exact = unc.exact_tracking
            arm.gravity_compensation = unc.gravity_compensation
            arm.make_sensor(unc.sensor_gain[mount.name], unc.sensor_noise,
                            unc.sensor_offset[mount.name], rng)
            arm.sensor.gravity_model = unc.sensor_gravity_model  # type: ignore[union-attr]
            self._arms[mount.name] = arm
        scene = BUILDERS[scenario.task](c, self._arms, unc, params)
        self._scene = scene
        # A real arm has its tracking error all the time: it arrives at its start pose off by
        # its joint offsets and closes its jaws on the part where it actually is. So the
        # arms start on their targets plus the offsets (the PD then holds them there, with no
        # step when the cycles begin), a part one hand holds goes with that hand's tool (the
        # grasp the scene drew is kept), and a part both hold stays put: each grasp closes where
        # its hand is, so the closed chain starts without internal force and builds it up only
        # as the error changes along the path. (The offsets used to be switched on after the
        # tare: a step that jolted a closed chain at the start of every practice step.)
        holders = [scene.holds.get(name) for name in self._arms]
        for name, arm in self._arms.items():
            arm.joint_offsets = unc.joint_offsets[name].copy()
            part = scene.holds.get(name)
            alone = part is not None and holders.count(part) == 1
            self._start_with_error(arm, scene.parts[part] if alone else None)
        if scene.coupling is not None and any(map(self._starts_off_target, self._arms.values())):
            scene.coupling.reset()  # the parts moved with their hands: take their poses anew
        self._grasps = {}
        for name, arm in self._arms.items():
            part = scene.holds.get(name)
            if part is None:
                self._grasps[name] = None
                continue
            g = Grasp(c, arm.body, arm.tool_link, scene.parts[part],
                      scene.grip.get(part, unc.grasp_max_force))
            g.attach()
            self._grasps[name] = g
            arm.gripper_closed = True
            arm.finger_target = scene.widths.get(part, 0.0)
            arm.set_configuration(self._start_configuration(arm), arm.finger_target)
        self._update_payloads()
        self._collect_link_shapes()
        self._index_link_poses()
        self._nonfinite = False
        if self.gui:
            distance, yaw, pitch, target = CAMERA
            pb.resetDebugVisualizerCamera(distance, yaw, pitch, target, physicsClientId=c)
        for arm in self._arms.values():
            arm.refresh()
            arm.sensor.reset(arm.raw_wrench())  # type: ignore[union-attr]
        for _ in range(SETTLE_CYCLES):
            self.step()
        for name, arm in self._arms.items():
            # the filter and the delay line settled on the reading, its noise averaged over the
            # last still cycles (a real tare averages too): reset applies the gain,
            # so it gets the reading without it (given the reading itself, a sensor whose gain
            # is not 1 drifted from its tare by gain * (1 - gain) times its load)
            sensor = arm.sensor
            assert sensor is not None
            sensor.reset(sensor.still_reading() / sensor.gain)
            self.tare(name)
            self._rest_force[name] = self._world_force(arm)
            arm.vibration_amplitude = unc.vibration_amplitude
        self.scenario, self.seed = scenario, seed
        self._t, self._steps = 0.0, 0

    @staticmethod
    def view_point() -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The eye position and the point it looks at (world, m) of the GUI's camera, so
        that a recording's 3D view opens on what the GUI window shows."""
        distance, yaw, pitch, target = CAMERA
        view = np.array(pb.computeViewMatrixFromYawPitchRoll(
            target, distance, yaw, pitch, 0.0, 2)).reshape(4, 4).T  # column-major floats
        eye = -view[:3, :3].T @ view[:3, 3]  # the camera's origin in the world
        return (tuple(float(v) for v in eye), tuple(float(v) for v in target))

    def _start_with_error(self, arm: SimArm, part: int | None) -> None:
        """Put `arm` where it actually is at its start pose: its IK target (`last_target`)
        plus its joint offsets, and `part` (held by it alone) along with its tool. An arm in
        the exact-tracking mode, or without offsets, stays on its target."""
        if not self._starts_off_target(arm):
            return
        c = self.client
        p0, r0 = arm.tool_pose()
        if part is not None:
            pp, pq = pb.getBasePositionAndOrientation(part, physicsClientId=c)
            rel_p, rel_r = r0.T @ (np.array(pp) - p0), r0.T @ quat_to_matrix(pq)
        arm.set_configuration(self._start_configuration(arm))
        if part is not None:
            p1, r1 = arm.tool_pose()
            pb.resetBasePositionAndOrientation(part, (p1 + r1 @ rel_p).tolist(),
                                               matrix_to_quat(r1 @ rel_r).tolist(),
                                               physicsClientId=c)

    @staticmethod
    def _starts_off_target(arm: SimArm) -> bool:
        """Whether the arm holds its start pose off its target: it has joint offsets and is
        not in the exact-tracking mode."""
        return not arm.exact and bool(arm.joint_offsets.any())

    @classmethod
    def _start_configuration(cls, arm: SimArm) -> np.ndarray:
        """Where the arm's joints are while it holds its start pose: off its target by the
        joint offsets, or on it."""
        if cls._starts_off_target(arm):
            return arm.last_target + arm.joint_offsets
        return arm.last_target

    def _arm(self, arm: str) -> SimArm:
        try:
            return self._arms[arm]
        except KeyError:
            if not self._arms:
                raise RuntimeError("the cell has no scene: call reset(scenario, seed)") from None
            raise ValueError(f"unknown arm {arm!r}; the cell's arms are "
                             f"{', '.join(self.arms)}") from None

    # --- the control cycle ------------------------------------------------------------------

    def step(self) -> None:
        if self._scene is None:
            raise RuntimeError("the cell has no scene yet: call reset(scenario, seed)")
        c = self.client
        arms = list(self._arms.values())
        for arm in arms:
            arm.apply_control(self._t)
        coupling = self._scene.coupling
        for _ in range(self.desc.physics_steps_per_cycle):
            for arm in arms:
                arm.torque_step()
            if coupling is not None:
                coupling.apply()
            pb.stepSimulation(physicsClientId=c)
            for arm in arms:
                arm.sample()
        self._steps += self.desc.physics_steps_per_cycle
        self._t += self.control_period
        for arm in arms:
            arm.end_cycle()
            if not np.isfinite(arm._cache["raw"]).all():
                self._nonfinite = True  # the NaN reaches the wrench: the interpreter aborts
        lost = False
        for name, g in self._grasps.items():
            if g is not None and g.constraint is not None:
                k = self._arms[name]._cache
                lost |= not g.check((k["tool_position"], k["tool_rotation"]))
        if lost:
            self._update_payloads()

    def state(self, arm: str) -> ArmState:
        a = self._arm(arm)
        g = self._grasps.get(arm)
        return a.state(holding=g is not None and g.holding)

    def command(self, arm: str, translation: np.ndarray, rotation: np.ndarray,
                frame: str = "tool") -> None:
        a = self._arm(arm)
        dx = np.asarray(translation, dtype=float).reshape(-1)
        dr = np.asarray(rotation, dtype=float).reshape(-1)
        if dx.shape != (3,) or dr.shape != (3,):
            raise ValueError(f"command({arm!r}): translation and rotation must have 3 values, "
                             f"got {dx.shape} and {dr.shape}")
        if not (np.isfinite(dx).all() and np.isfinite(dr).all()):
            raise ValueError(f"command({arm!r}): non-finite increment {dx} {dr}")
        if not (dx.any() or dr.any()) and frame in ("tool", "world", "base"):
            return  # a holding hand, commanded nothing, every cycle
        a.command_position, a.command_rotation = apply_increment(
            a.command_position, a.command_rotation, dx, dr, frame)

    def open_gripper(self, arm: str) -> None:
        a = self._arm(arm)
        g = self._grasps.get(arm)
        if g is not None:
            g.release()
        a.finger_target, a.gripper_closed = FINGER_OPEN, False
        self._update_payloads()

    def close_gripper(self, arm: str) -> None:
        a = self._arm(arm)
        a.gripper_closed = True
        g = self._grasps.get(arm)
        part = self._part_between_fingers(a, None if g is None else g.part)
        if part is None:
            a.finger_target = 0.0
            return
        assert self._scene is not None
        body = self._scene.parts[part]
        if g is None or g.part != body:
            max_force = self._scene.grip.get(part, self._default_grip())
            g = Grasp(self.client, a.body, a.tool_link, body, max_force)
            self._grasps[arm] = g
        g.attach()
        a.finger_target = self._scene.widths.get(part, 0.0)
        self._update_payloads()

    def _update_payloads(self) -> None:
        """Tell each arm's gravity feed-forward what it holds: a part held by one hand at its
        centre of mass; a part shared by both hands (closed chain) half at each tool centre
        point, so the feed-forward adds no internal force."""
        assert self._scene is not None
        c = self.client
        holders: dict[int, int] = {}
        for g in self._grasps.values():
            if g is not None and g.holding:
                holders[g.part] = holders.get(g.part, 0) + 1
        for name, a in self._arms.items():
            g = self._grasps.get(name)
            a.payload_mass, a.payload_com = 0.0, np.zeros(3)
            a._gravity_age = 0  # the feed-forward is recomputed with the new payload
            if g is None or not g.holding:
                continue
            m = pb.getDynamicsInfo(g.part, -1, physicsClientId=c)[0]
            if holders[g.part] > 1:
                a.payload_mass = m / holders[g.part]
                continue
            tcp, rot = a.tool_pose()
            com = np.array(pb.getBasePositionAndOrientation(g.part, physicsClientId=c)[0])
            a.payload_mass, a.payload_com = m, rot.T @ (com - tcp)
        for a in self._arms.values():
            if a.sensor is not None and a.sensor.gravity_model:
                a.update_sensor_load()

    def _default_grip(self) -> float:
        p = scenario_params(self.scenario) if self.scenario else {}
        return 2.0 * p.get("grip_friction", 0.5) * p.get("grip_force_n", 40.0)

    def _part_between_fingers(self, a: SimArm, held_before: int | None = None) -> str | None:
        """The movable part whose bounding box contains the tool centre point, if any; the part
        the hand held before wins (a nut's box holds the bolt screwed into it)."""
        assert self._scene is not None
        tcp, _ = a.tool_pose()
        found: list[tuple[str, int]] = []
        for name, body in self._scene.parts.items():
            if pb.getDynamicsInfo(body, -1, physicsClientId=self.client)[0] <= 0.0:
                continue  # fixed scenery cannot be grasped
            lo, hi = pb.getAABB(body, -1, physicsClientId=self.client)
            if np.all(tcp > np.array(lo) - CAPTURE_MARGIN) and np.all(
                    tcp < np.array(hi) + CAPTURE_MARGIN):
                found.append((name, body))
        for name, body in found:
            if body == held_before:
                return name
        return found[0][0] if found else None

    def tare(self, arm: str) -> None:
        self._arm(arm).sensor.tare()  # type: ignore[union-attr]

    def stop(self) -> None:
        for a in self._arms.values():
            a.command_position, a.command_rotation = a.tool_pose()

    def time(self) -> float:
        return self._t

    def physics_steps(self) -> int:
        return self._steps

    # --- ground truth and drawing -----------------------------------------------------------

    def _world_force(self, a: SimArm) -> np.ndarray:
        raw = a._cache.get("raw", np.zeros(6))
        return a._cache["tool_rotation"] @ raw[:3]

    def diagnostics(self) -> dict[str, float]:
        out: dict[str, float] = {"time": self._t, "nonfinite": float(self._nonfinite)}
        forces = {}
        for name, a in self._arms.items():
            g = self._grasps.get(name)
            drift = g.drift() if g is not None else (0.0, 0.0)
            out[f"{name}.tracking_error"] = a.tracking_error()
            out[f"{name}.grasp_drift"] = drift[0]
            out[f"{name}.grasp_drift_angle"] = drift[1]
            out[f"{name}.holding"] = float(g is not None and g.holding)
            raw = a._cache.get("raw", np.zeros(6))
            for i, k in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
                out[f"{name}.raw_{k}"] = float(raw[i])
            forces[name] = self._world_force(a) - self._rest_force.get(name, np.zeros(3))
        if self._scene is not None and self._scene.closed_chain and len(forces) == 2:
            # The loads the ledge puts on the two hands: their common part accelerates the
            # ledge, half their difference squeezes or stretches it (the internal force).
            internal = 0.5 * (forces["bolt_hand"] - forces["nut_hand"])
            out["internal_force"] = float(np.linalg.norm(internal))
            for i, k in enumerate("xyz"):
                out[f"internal_force_{k}"] = float(internal[i])
        if self._scene is not None and "ledge" in self._scene.parts:
            pos, _ = pb.getBasePositionAndOrientation(self._scene.parts["ledge"],
                                                      physicsClientId=self.client)
            for i, k in enumerate("xyz"):
                out[f"ledge.{k}"] = float(pos[i])
        if self._scene is not None:
            for k, v in self._scene.nominal.items():
                out[f"scene.{k}"] = float(v)
            if self._scene.bolt is not None and self._scene.block is not None:
                # Ground truth of the screwing geometry: bolt tip and hole entrance, world.
                tip, _ = bolt_part_pose(self.client, self._scene.parts["bolt"], self._scene.bolt)
                bp, bq = block_part_pose(self.client, self._scene.parts["block"])
                hole = np.array(bp) + quat_to_matrix(bq) @ np.array(
                    self._scene.block.hole_position)
                for i, k in enumerate("xyz"):
                    out[f"bolt.tip_{k}"] = float(tip[i])
                    out[f"hole.{k}"] = float(hole[i])
            coupling = self._scene.coupling
            if coupling is not None:
                out["thread_state"] = THREAD_STATES.get(str(coupling.state), -1.0)
                for k, v in coupling.diagnostics().items():
                    out[f"thread.{k}"] = float(v)
        return out

    def _collect_link_shapes(self) -> None:
        c = self.client
        self._link_shapes = []
        for name, a in self._arms.items():
            data = pb.getVisualShapeData(a.body, physicsClientId=c)
            per_link: dict[int, int] = {}
            for d in data:
                per_link[d[1]] = per_link.get(d[1], 0) + 1
            seen: dict[int, int] = {}
            for d in data:
                link, geom, dims, pos, rgba = d[1], d[2], d[3], d[5], d[7]
                label = "base" if link < 0 else pb.getJointInfo(
                    a.body, link, physicsClientId=c)[12].decode()
                k = seen.get(link, 0)
                seen[link] = k + 1
                shape_name = f"{name}/{label}" + (f"/{k}" if per_link[link] > 1 else "")
                if geom == pb.GEOM_BOX:
                    kind, size = "box", tuple(float(v) / 2 for v in dims[:3])
                elif geom == pb.GEOM_CYLINDER:
                    kind, size = "cylinder", (float(dims[1]), float(dims[0]))
                elif geom == pb.GEOM_SPHERE:
                    kind, size = "sphere", (float(dims[0]),)
                else:
                    continue
                color = tuple(int(round(v * _RGB)) for v in rgba[:3])
                shape = VisualShape(shape_name, kind, size, color, offset=np.array(pos, float))
                self._link_shapes.append((shape, a.body, link))

    def visual_shapes(self) -> list[VisualShape]:
        scene_shapes = self._scene.shapes if self._scene is not None else []
        return [s for s, _, _ in self._link_shapes] + list(scene_shapes)

    def body_poses(self) -> dict[str, BodyPose]:
        """Link frames for the arms' shapes, centre-of-mass frames for the parts' shapes."""
        c = self.client
        link_poses = self._fixed_link_poses.copy()  # the arms' bases are fixed: posed at reset
        for body, links in self._moving_links.items():
            # one batched query per arm (each PyBullet query copies its whole state buffer)
            states = pb.getLinkStates(body, links, computeForwardKinematics=True,
                                      physicsClientId=c)
            for link, ls in zip(links, states, strict=True):
                link_poses[(body, link)] = BodyPose(np.array(ls[4]), np.array(ls[5]))
        out = {shape.name: link_poses[(body, link)] for shape, body, link in self._link_shapes}
        if self._scene is not None:
            part_cache: dict[int, BodyPose] = {}
            for name, body in self._scene.shape_body.items():
                if body not in part_cache:
                    pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
                    part_cache[body] = BodyPose(np.array(pos), np.array(orn))
                out[name] = part_cache[body]
        return out

    def _index_link_poses(self) -> None:
        """After a reset: the poses of the arms' fixed base links (frame = centre of mass
        composed with the inverse inertial frame), and the moving links to query per call."""
        c = self.client
        self._fixed_link_poses = {}
        self._moving_links = {}
        for _, body, link in self._link_shapes:
            if link < 0:
                if (body, link) not in self._fixed_link_poses:
                    pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
                    info = pb.getDynamicsInfo(body, -1, physicsClientId=c)
                    inv = pb.invertTransform(info[3], info[4])
                    pos, orn = pb.multiplyTransforms(pos, orn, inv[0], inv[1])
                    self._fixed_link_poses[(body, link)] = BodyPose(np.array(pos),
                                                                     np.array(orn))
            elif link not in self._moving_links.setdefault(body, []):
                self._moving_links[body].append(link)

    def close(self) -> None:
        if self.client >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> PyBulletCell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


