"""The thread coupling in a minimal real PyBullet scene: a fixed block and a bolt held by a
driven 'gripper' body (a stand-in for the cell's hand, not for the thread)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from skilllang.cell.parts import BlockGeometry, BoltGeometry, create_block, create_bolt
from skilllang.cell.thread import STATE_CODE, ThreadCoupling, ThreadParams, stable_stiffness

DT = 1.0 / 240.0
G = 9.81


class Rig:
    """Block fixed with its hole axis along world +z (hole entrance at the origin); the bolt is
    grasped by a 0.5 kg gripper body through a fixed constraint with a finite maximum force; the
    gripper slides freely along its own z axis (a prismatic constraint to the world, whose pivot
    and orientation are moved each step) and is pushed down with a set force."""

    GRIPPER_MASS = 0.5
    GRASP_FORCE = 200.0  # N, maximum force of the grasp constraint

    def __init__(
        self,
        params: ThreadParams | None = None,
        bolt: BoltGeometry | None = None,
        block: BlockGeometry | None = None,
        tip: tuple[float, float, float] = (0.0, 0.0, 0.004),
        dt: float = DT,
        block_yaw: float = 0.0,
        block_held: bool = False,
        gravity: tuple[float, float, float] = (0.0, 0.0, -G),
    ) -> None:
        self.c = pb.connect(pb.DIRECT)
        pb.setGravity(*gravity, physicsClientId=self.c)
        self.g_z = -gravity[2]  # what the push compensates on the gripper
        pb.setTimeStep(dt, physicsClientId=self.c)
        self.bolt_geom = bolt or BoltGeometry()
        self.block_geom = block or BlockGeometry()
        self.dt = dt
        # the block turned by block_yaw about world z, placed so its hole entrance is the origin
        q_block = pb.getQuaternionFromEuler([0.0, 0.0, block_yaw])
        hole = pb.rotateVector(q_block, self.block_geom.hole_position)
        centre = [-hole[0], -hole[1], -hole[2]]
        self.block = create_block(
            self.c, self.block_geom, centre, q_block, fixed=not block_held
        )
        self.block_hold: int | None = None
        if block_held:  # a fixture holds it: a fixed constraint to the world, finite force
            self.block_hold = pb.createConstraint(
                self.block, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], centre,
                childFrameOrientation=q_block, physicsClientId=self.c,
            )
            pb.changeConstraint(self.block_hold, maxForce=500.0, physicsClientId=self.c)
        self.bolt = create_bolt(self.c, self.bolt_geom, tip)
        half = 0.015
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=self.c)
        top = tip[2] + self.bolt_geom.length + half
        self.gripper = pb.createMultiBody(
            self.GRIPPER_MASS, col, -1, basePosition=[tip[0], tip[1], top], physicsClientId=self.c
        )
        pb.setCollisionFilterPair(self.gripper, self.bolt, -1, -1, 0, physicsClientId=self.c)
        pb.setCollisionFilterPair(self.gripper, self.block, -1, -1, 0, physicsClientId=self.c)
        self.x, self.y = tip[0], tip[1]
        self.angle = 0.0  # clockwise seen from above (the head), rad
        self.tilt = 0.0  # about world x, rad
        self.push = 0.0  # N, downward on the gripper (its weight is compensated)
        self.slide = pb.createConstraint(
            self.gripper, -1, -1, -1, pb.JOINT_PRISMATIC, [0, 0, 1], [0, 0, 0],
            [self.x, self.y, top], physicsClientId=self.c,
        )
        self.grasp: int | None = None
        self.regrasp()
        self.coupling = ThreadCoupling(
            self.c, self.bolt, self.block, self.bolt_geom, self.block_geom, params
        )
        self.log: list[dict[str, float]] = []

    def regrasp(self) -> None:
        """Fix the bolt to the gripper where it is now (the cell's close_gripper)."""
        c = self.c
        if self.grasp is not None:
            pb.removeConstraint(self.grasp, physicsClientId=c)
        pg, qg = pb.getBasePositionAndOrientation(self.gripper, physicsClientId=c)
        pbolt, qb = pb.getBasePositionAndOrientation(self.bolt, physicsClientId=c)
        inv_p, inv_q = pb.invertTransform(pg, qg)
        rel_p, rel_q = pb.multiplyTransforms(inv_p, inv_q, pbolt, qb)
        self.grasp = pb.createConstraint(
            self.gripper, -1, self.bolt, -1, pb.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0],
            parentFrameOrientation=rel_q, physicsClientId=c,
        )
        pb.changeConstraint(self.grasp, maxForce=self.GRASP_FORCE, physicsClientId=c)

    def release(self) -> None:
        """Open the hand: the bolt is let go and the push stops (the gripper floats)."""
        self.push = 0.0
        if self.grasp is not None:
            pb.removeConstraint(self.grasp, physicsClientId=self.c)
            self.grasp = None

    def step(self, n: int = 1) -> None:
        c = self.c
        for _ in range(n):
            q = pb.getQuaternionFromEuler([self.tilt, 0.0, -self.angle])
            pg = pb.getBasePositionAndOrientation(self.gripper, physicsClientId=c)[0]
            pb.changeConstraint(
                self.slide, jointChildPivot=[self.x, self.y, pg[2]], jointChildFrameOrientation=q,
                maxForce=2000.0, physicsClientId=c,
            )
            up = self.GRIPPER_MASS * self.g_z - self.push
            pb.applyExternalForce(
                self.gripper, -1, [0, 0, up], pg, pb.WORLD_FRAME, physicsClientId=c
            )
            self.coupling.apply()
            pb.stepSimulation(physicsClientId=c)
            d = self.coupling.diagnostics()
            d["state"] = float(STATE_CODE[self.coupling.state])
            d["angle"] = self.angle
            self.log.append(d)

    def turn(self, radians: float, speed: float = 2.0) -> None:
        """Turn the gripper by `radians` (clockwise positive) at `speed` rad/s."""
        n = max(1, int(abs(radians) / (speed * self.dt)))
        for _ in range(n):
            self.angle += radians / n
            self.step()

    def series(self, key: str, start: int = 0) -> np.ndarray:
        return np.array([d[key] for d in self.log[start:]])

    def close(self) -> None:
        pb.disconnect(self.c)


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def start_on_thread(r: Rig, push: float = 3.0) -> None:
    """Centre the bolt over the hole and let it drop onto the thread start."""
    r.push = push
    r.step(int(0.5 / r.dt))


def notch_and_engage(r: Rig) -> None:
    """Notch find (counterclockwise until the start drops) then screw in one turn clockwise."""
    start_on_thread(r)
    r.turn(-1.2 * math.tau, speed=3.0)
    r.turn(1.0 * math.tau, speed=3.0)
    assert r.coupling.state == "engaged"


def test_face_contact_force_before_insertion():
    r = Rig(tip=(0.004, 0.0, 0.003))  # 4 mm off the axis: beyond hole and chamfer
    try:
        r.push = 3.0
        r.step(240)
        d = r.log[-1]
        assert r.coupling.state == "free"
        weight = r.bolt_geom.mass * G
        assert d["axial_force"] == pytest.approx(3.0 + weight, rel=0.02)
        assert 0.0 < d["depth"] < 1e-3  # a fraction of a mm into the face
        # the grasp feels the push as the face's reaction
        fz = pb.getConstraintState(r.grasp, physicsClientId=r.c)[2]
        assert fz == pytest.approx(3.0, rel=0.02)
        # without a push the face only carries the bolt's weight
        r.push = 0.0
        r.step(240)
        assert r.log[-1]["axial_force"] == pytest.approx(weight, rel=0.05)
    finally:
        r.close()


def test_bolt_drops_into_the_hole_over_its_axis(rig):
    start_on_thread(rig)
    d = rig.log[-1]
    assert rig.coupling.state == "on_start"
    assert d["depth"] > rig.block_geom.chamfer  # below the chamfer, resting on the start flank


def test_counterclockwise_on_the_start_gives_one_impulse_per_turn():
    r = Rig(params=ThreadParams(start_angle=math.pi))  # start mid-ramp, half a turn from a drop
    try:
        start_on_thread(r)
        i0 = len(r.log)
        r.turn(-3 * math.tau, speed=3.0)
        fa = r.series("axial_force", i0)
        states = set(r.series("state", i0))
        assert states == {STATE_CODE["on_start"]}
        high = fa > 2.0 * r.push
        rises = int(np.sum(high[1:] & ~high[:-1]))
        assert rises == 3
        # before each impulse the support fell away: the bolt dropped by about one pitch
        depth = r.series("depth", i0)
        assert depth.max() - depth.min() == pytest.approx(r.bolt_geom.pitch, rel=0.15)
        # the ground truth counts the thread starts passed: one less per drop, and it steps
        # down only at the drops (where the impulses rise)
        start_turn = r.series("start_turn", i0)
        assert start_turn[0] - start_turn[-1] == 3
        assert set(np.diff(start_turn)) <= {0.0, -1.0}
    finally:
        r.close()


@pytest.mark.parametrize("dt", [1.0 / 240.0, 1.0 / 1000.0])
def test_clockwise_turns_advance_one_pitch_each(dt):
    rig = Rig(dt=dt)
    try:
        _advance_one_pitch_per_turn(rig)
    finally:
        rig.close()


def _advance_one_pitch_per_turn(rig: Rig) -> None:
    notch_and_engage(rig)
    d0 = rig.log[-1]
    rig.turn(3 * math.tau, speed=3.0)
    d1 = rig.log[-1]
    assert rig.coupling.state == "engaged"
    turns = d1["turns"] - d0["turns"]
    assert turns == pytest.approx(3.0, rel=0.01)
    advance = d1["depth"] - d0["depth"]
    assert advance == pytest.approx(turns * rig.bolt_geom.pitch, rel=0.05)
    # screwing against friction: the thread's torque on the bolt is counterclockwise
    assert d1["axis_torque"] < 0.0


def test_seating_gives_a_torque_impulse_about_the_axis(rig):
    notch_and_engage(rig)
    i0 = len(rig.log)
    while rig.coupling.state != "seated":
        rig.turn(0.05, speed=3.0)
        assert len(rig.log) - i0 < 20000, "never seated"
    running = np.abs(rig.series("axis_torque", i0))
    i1 = len(rig.log)
    rig.turn(0.15, speed=3.0)
    after = np.abs(rig.series("axis_torque", i1))
    assert after.max() > 10.0 * np.median(running)
    # the hand feels it: the grasp constraint carries the whole torque about the axis
    grasp_tz = pb.getConstraintState(rig.grasp, physicsClientId=rig.c)[5]
    assert grasp_tz == pytest.approx(-rig.log[-1]["axis_torque"], rel=0.02)
    assert abs(grasp_tz) > 0.3
    assert rig.log[-1]["head_force"] > 0.0
    assert rig.log[-1]["depth"] == pytest.approx(rig.bolt_geom.thread_length, abs=5e-4)
    g = rig.coupling.geometry
    seat_turns = (g.thread_length + g.top) / g.pitch  # from the thread top to the head
    assert rig.log[i1]["engaged_turns"] == pytest.approx(seat_turns, abs=0.05)


def cross_force_swing(offset: float) -> tuple[float, float]:
    """Screw in, regrasp the bolt `offset` off the gripper's axis, turn; returns the amplitude
    of the cross force (world x) and its dominant frequency over the rotation frequency."""
    r = Rig()
    try:
        notch_and_engage(r)
        r.release()
        r.x += offset  # the gripper's axis moves; the bolt stays in the thread
        r.step(60)
        r.regrasp()
        r.push = 3.0
        speed = 2.0
        i0 = len(r.log)
        r.turn(3 * math.tau, speed=speed)
        fx = r.series("radial_force_x", i0)
        assert set(r.series("state", i0)) == {STATE_CODE["engaged"]}
        spectrum = np.abs(np.fft.rfft(fx - fx.mean()))
        freqs = np.fft.rfftfreq(len(fx), DT)
        f_peak = freqs[int(np.argmax(spectrum))]
        return 0.5 * (fx.max() - fx.min()), f_peak / (speed / math.tau)
    finally:
        r.close()


def test_off_centre_grasp_gives_a_cross_force_at_the_rotation_frequency():
    amp_2, ratio_2 = cross_force_swing(0.002)
    amp_05, _ = cross_force_swing(0.0005)
    assert ratio_2 == pytest.approx(1.0, abs=0.1)  # bins are 1/3 apart over three turns
    assert amp_2 > 3.0 * amp_05
    assert amp_2 == pytest.approx(0.002 * ThreadParams().k_radial, rel=0.05)


def test_large_tilt_jams_and_resists_rotation(rig):
    notch_and_engage(rig)
    rig.turn(0.5 * math.tau, speed=3.0)
    for _ in range(60):
        rig.tilt += math.radians(10.0) / 60
        rig.step()
    assert rig.coupling.state == "jammed"
    i0 = len(rig.log)
    rig.turn(0.3, speed=1.0)
    fric = rig.series("friction_torque", i0)
    assert fric[-1] < -ThreadParams().jam_torque  # resists the clockwise turn
    assert rig.coupling.state == "jammed"


def test_counterclockwise_unscrews(rig):
    notch_and_engage(rig)
    rig.turn(2 * math.tau, speed=3.0)
    d0 = rig.log[-1]
    rig.turn(-2 * math.tau, speed=3.0)
    d1 = rig.log[-1]
    assert d0["depth"] - d1["depth"] == pytest.approx(2 * rig.bolt_geom.pitch, rel=0.05)
    rig.turn(-1.5 * math.tau, speed=3.0)
    assert rig.coupling.state == "on_start"  # out of the thread, back on its start


def test_a_bolt_pulled_out_without_turning_leaves_the_thread(rig):
    # The thread is a spring of k_axial along the helix: pulled back far enough the tip left the
    # hole while the state stayed engaged, and the 'thread' pulled it back from outside.
    notch_and_engage(rig)
    rig.push = -30.0  # N, pulling out, not turning (k_axial x the tip's 6 mm under the top: 18 N)
    rig.step(int(0.5 / rig.dt))
    assert rig.coupling.state in ("on_start", "free")
    assert rig.log[-1]["depth"] < -rig.coupling.geometry.top  # above the thread's top
    assert abs(rig.log[-1]["axial_force"]) < 1.0  # nothing holds it any more


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -G), (-G, 0.0, 0.0)], ids=["along", "across"])
def test_released_bolt_stays_put(gravity):
    rig = Rig(gravity=gravity)  # gravity along the hole axis, or across it (a horizontal bolt)
    try:
        _released_bolt_stays_put(rig)
    finally:
        rig.close()


def _released_bolt_stays_put(rig: Rig) -> None:
    notch_and_engage(rig)
    rig.turn(1.5 * math.tau, speed=3.0)
    rig.push = 0.0
    rig.step(60)
    d0 = rig.log[-1]
    rig.release()
    rig.x += 0.03  # the hand goes away
    rig.step(480)
    d1 = rig.log[-1]
    assert rig.coupling.state == "engaged"
    assert d1["depth"] == pytest.approx(d0["depth"], abs=2e-4)
    assert d1["turns"] == pytest.approx(d0["turns"], abs=1e-3)
    # taken again, it screws on from where it was
    rig.x -= 0.03
    rig.step(60)
    rig.regrasp()
    rig.push = 3.0
    rig.turn(math.tau, speed=3.0)
    squeeze = rig.push / ThreadParams().k_axial  # the push compresses the flank again
    expected = d1["depth"] + rig.bolt_geom.pitch + squeeze
    assert rig.log[-1]["depth"] == pytest.approx(expected, abs=1e-4)


def test_released_nut_stays_on_the_bolt_and_screws_on_when_held_again():
    """Screwing with both hands: the hand holding a light nut lets go of it while the bolt is in
    the thread. The self-locking thread holds the nut where it is (without the lock, the nut
    hung on the penalty springs, which its small mass makes soft, and tilted until it jammed)."""
    nut = BlockGeometry(size=(0.03, 0.03, 0.02), mass=0.03)
    rig = Rig(block=nut, block_held=True, gravity=(-G, 0.0, 0.0))  # the weight across the axis
    try:
        notch_and_engage(rig)
        rig.turn(1.0 * math.tau, speed=3.0)
        rig.push = 0.0
        rig.step(60)
        d0 = rig.log[-1]
        assert rig.block_hold is not None
        pb.removeConstraint(rig.block_hold, physicsClientId=rig.c)  # the nut-hand opens
        rig.block_hold = None
        rig.step(480)  # 2 s
        d1 = rig.log[-1]
        assert rig.coupling.state == "engaged"
        assert d1["depth"] == pytest.approx(d0["depth"], abs=2e-4)
        assert d1["turns"] == pytest.approx(d0["turns"], abs=1e-3)
        assert d1["tilt"] < math.radians(1.0)
        # held again where it is now, the nut takes the bolt on by a pitch per turn
        pos, orn = pb.getBasePositionAndOrientation(rig.block, physicsClientId=rig.c)
        rig.block_hold = pb.createConstraint(
            rig.block, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos,
            childFrameOrientation=orn, physicsClientId=rig.c)
        pb.changeConstraint(rig.block_hold, maxForce=500.0, physicsClientId=rig.c)
        rig.push = 3.0
        rig.step(60)
        d2 = rig.log[-1]
        rig.turn(math.tau, speed=3.0)
        assert rig.log[-1]["depth"] - d2["depth"] == pytest.approx(rig.bolt_geom.pitch, rel=0.05)
    finally:
        rig.close()


def test_block_held_by_a_fixture_feels_the_opposite_force_and_frames_follow_the_block():
    # the block turned and its hole off-centre: the hole frame must follow both
    block = BlockGeometry(hole_offset=(0.012, -0.006))
    r = Rig(block=block, block_yaw=0.7, block_held=True)
    try:
        notch_and_engage(r)
        r.turn(math.tau, speed=3.0)
        d = r.log[-1]
        assert r.coupling.state == "engaged"
        assert d["radial_offset"] < 1e-4
        # the fixture carries the push (and the bolt's weight) that the thread takes from the bolt
        fz = pb.getConstraintState(r.block_hold, physicsClientId=r.c)[2]
        block_weight = block.mass * G
        assert abs(fz) == pytest.approx(3.0 + r.bolt_geom.mass * G + block_weight, rel=0.03)
    finally:
        r.close()



def oblique_swing(tilt_deg: float) -> tuple[float, float, set[float]]:
    """Regrasp the bolt tilted by `tilt_deg` in the gripper, turn two turns; returns the cross
    force amplitude, its dominant frequency over the rotation frequency, and the states."""
    r = Rig()
    try:
        notch_and_engage(r)
        r.release()
        for _ in range(60):  # the open gripper tilts; the bolt stays in the thread
            r.tilt += math.radians(tilt_deg) / 60
            r.step()
        r.regrasp()
        r.push = 3.0
        for _ in range(120):  # upright again: now the bolt is tilted in the thread
            r.tilt -= math.radians(tilt_deg) / 120
            r.step()
        speed = 2.0
        i0 = len(r.log)
        r.turn(2 * math.tau, speed=speed)
        fx = r.series("radial_force_x", i0)
        spectrum = np.abs(np.fft.rfft(fx - fx.mean()))
        f_peak = np.fft.rfftfreq(len(fx), DT)[int(np.argmax(spectrum))]
        return 0.5 * (fx.max() - fx.min()), f_peak / (speed / math.tau), set(r.series("state", i0))
    finally:
        r.close()


def test_oblique_grasp_gives_a_cyclic_cross_force_growing_with_the_tilt():
    amp_2, ratio_2, states_2 = oblique_swing(2.0)
    amp_1, _, states_1 = oblique_swing(1.0)
    assert states_1 == states_2 == {STATE_CODE["engaged"]}  # small tilts do not jam
    assert ratio_2 == pytest.approx(1.0, abs=0.1)  # bins are 1/2 apart over two turns
    assert amp_2 == pytest.approx(2.0 * amp_1, rel=0.05)
    assert amp_1 > 0.5


def test_a_bolt_placed_in_the_thread_starts_engaged_and_screws_on():
    depth = 0.009
    r = Rig(tip=(0.0, 0.0, -depth))
    try:
        assert r.coupling.state == "engaged"
        r.push = 3.0
        r.step(120)
        d0 = r.log[-1]
        assert abs(d0["helix_error"]) < 2e-3  # no jump: it was put on its helix
        r.turn(math.tau, speed=3.0)
        assert r.log[-1]["depth"] - d0["depth"] == pytest.approx(r.bolt_geom.pitch, rel=0.05)
    finally:
        r.close()


def test_bolt_released_on_the_thread_start_rests_there(rig):
    start_on_thread(rig)
    d0 = rig.log[-1]
    rig.release()
    rig.x += 0.03
    rig.step(720)
    tail = rig.log[-240:]
    assert rig.coupling.state == "on_start"
    depth = np.array([d["depth"] for d in tail])
    # only its weight on the flank now, through the flank's spring limited for a free 20 g part
    assert depth.max() - depth.min() < 1e-5
    k = ThreadParams().k_axial
    weight = rig.bolt_geom.mass * G
    k_free = stable_stiffness(k, rig.bolt_geom.mass, DT, ThreadParams().max_omega_dt)
    expected = d0["depth"] - (3.0 + weight) / k + weight / k_free
    assert depth[-1] == pytest.approx(expected, abs=5e-5)
    assert tail[-1]["turns"] == pytest.approx(d0["turns"], abs=0.01)
    assert max(d["radial_offset"] for d in tail) < 1e-4


def test_a_bolt_pressed_against_the_bore_wall_rests_on_the_thread_start():
    # 0.5 mm off the axis (beyond the 0.3 mm clearance), already below the chamfer
    r = Rig(tip=(0.0005, 0.0, -0.002))
    try:
        r.push = 3.0
        r.step(240)
        d = r.log[-1]
        assert r.coupling.state == "on_start"
        g = r.coupling.geometry
        # carried by the start flank (at most one pitch under the thread top), not fallen through
        assert d["depth"] < -g.top + g.pitch + 2e-3
        assert d["axial_force"] == pytest.approx(3.0 + r.bolt_geom.mass * G, rel=0.05)
        assert d["radial_force"] > 0.5  # the wall holds the tip off its axis
    finally:
        r.close()


def assert_inlined_pose_matches_the_helpers(rig) -> tuple[tuple, tuple]:
    """The coupling's inlined pose and relative velocity against the named helpers; returns
    (v_rel, w_rel)."""
    from skilllang.cell import thread as t

    c, cp = rig.c, rig.coupling
    pose = cp._poses()
    pos_b, q_b = pb.getBasePositionAndOrientation(rig.bolt, physicsClientId=c)
    pos_k, q_k = pb.getBasePositionAndOrientation(rig.block, physicsClientId=c)
    off = t.quat_rotate(q_k, cp._hole_in_block)
    hole_pos = tuple(p + o for p, o in zip(pos_k, off, strict=True))
    q_rel = t.quat_multiply(t.quat_conjugate(q_k), q_b)
    com = t.hole_coordinates(pos_b, hole_pos, q_k)
    cb = t.quat_rotate(q_rel, cp._com_bolt)
    tip = tuple(a - b for a, b in zip(com, cb, strict=True))
    for got, want in ((pose.hole_pos, hole_pos), (pose.q_rel, q_rel), (pose.com, com),
                      (pose.axis, t.quat_rotate(q_rel, (0.0, 0.0, 1.0))), (pose.tip, tip)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)

    v_b, w_b = pb.getBaseVelocity(rig.bolt, physicsClientId=c)
    v_k, w_k = pb.getBaseVelocity(rig.block, physicsClientId=c)
    tip_w = tuple(h + r for h, r in zip(hole_pos, t.quat_rotate(q_k, tip), strict=True))
    ob = t.cross(w_b, tuple(a - b for a, b in zip(tip_w, pos_b, strict=True)))
    ok = t.cross(w_k, tuple(a - b for a, b in zip(tip_w, pos_k, strict=True)))
    v = tuple(vb + o1 - vk - o2 for vb, o1, vk, o2 in zip(v_b, ob, v_k, ok, strict=True))
    w = tuple(a - b for a, b in zip(w_b, w_k, strict=True))
    v_rel, w_rel = cp._relative_velocity(pose)
    qi = t.quat_conjugate(q_k)
    np.testing.assert_allclose(v_rel, t.quat_rotate(qi, v), rtol=0, atol=1e-15)
    np.testing.assert_allclose(w_rel, t.quat_rotate(qi, w), rtol=0, atol=1e-15)
    return v_rel, w_rel


def test_written_out_pose_and_velocity_match_the_reference_helpers(rig):
    """apply() inlines quat_rotate/quat_multiply/hole_coordinates/cross for speed; on a moving,
    tilted, off-centre bolt they must give what the named helpers give (to rounding)."""
    from skilllang.cell import thread as t

    rig.x += 0.0015
    rig.tilt = math.radians(3.0)
    start_on_thread(rig)
    rig.turn(0.7, speed=3.0)
    cp = rig.coupling
    pose = cp._poses()
    v_rel, w_rel = assert_inlined_pose_matches_the_helpers(rig)
    assert math.hypot(*v_rel) > 0.0 or math.hypot(*w_rel) > 0.0  # it was moving
    # the inlined twist/unwrap of apply() gives the helpers' angle for this same pose
    theta_prev = cp.theta
    cp.apply()
    assert cp.theta == pytest.approx(
        t.unwrap_angle(theta_prev, t.clockwise_angle(pose.q_rel)), rel=0, abs=1e-15)


def test_written_out_pose_and_velocity_follow_a_turned_moving_block():
    """The same against the helpers with the block turned about all three axes and moving
    (the default rig's block sits still in the identity orientation, where a missing
    conjugate or a wrong sign of the block's own rotation would not show)."""
    rig = Rig(block_held=True, block_yaw=0.7)
    try:
        rig.x += 0.0015
        start_on_thread(rig)
        rig.turn(0.7, speed=3.0)
        c = rig.c
        pos_k, _ = pb.getBasePositionAndOrientation(rig.block, physicsClientId=c)
        pb.resetBasePositionAndOrientation(rig.block, pos_k,
                                           pb.getQuaternionFromEuler([0.2, -0.3, 0.7]),
                                           physicsClientId=c)
        pb.resetBaseVelocity(rig.block, [0.01, -0.02, 0.005], [0.3, -0.2, 0.5],
                             physicsClientId=c)
        v_rel, w_rel = assert_inlined_pose_matches_the_helpers(rig)
        assert math.hypot(*w_rel) > 0.1  # the block's own turn is in it
    finally:
        rig.close()
