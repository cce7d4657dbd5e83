"""The screwing task through the cell: bolt in the bolt-hand turned by the wrist (PyBullet)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pytest

from skilllang.cell import PyBulletCell, load_scenario
from skilllang.cell.api import ArmState, Scenario

B = "bolt_hand"
RATE = np.radians(90.0)  # rad/s, wrist turning speed
PUSH = -5.0  # N, the axial force held while turning (papers: a few N)


@pytest.fixture(scope="module")
def cell() -> Iterator[PyBulletCell]:
    c = PyBulletCell()
    yield c
    c.close()


@dataclass
class Driver:
    """A scripted skill: force control along approach (sign convention of api.py), turning and
    regrasping at the wrist limit; records every cycle."""

    cell: PyBulletCell
    log: list[dict[str, float]] = field(default_factory=list)

    def cycle(self, turn: float = 0.0, force: float | None = PUSH, dz: float = 0.0,
              world: np.ndarray | None = None) -> ArmState:
        s = self.cell.state(B)
        if force is not None:
            # A positive correction along +Z lowers Fz: move on while Fz is above the target.
            dz = float(np.clip(2e-4 * (s.wrench[2] - force), -4e-4, 4e-4))
        self.cell.command(B, np.array([0.0, 0.0, dz]), np.array([0.0, 0.0, turn]))
        if world is not None:
            self.cell.command(B, world, np.zeros(3), frame="world")
        self.cell.step()
        s = self.cell.state(B)
        d = self.cell.diagnostics()
        f_base = s.tool_rotation @ s.wrench[:3]
        self.log.append({"fz": s.wrench[2], "tz": s.wrench[5], "wrist": s.wrist_angle,
                         "fbx": f_base[0], "fby": f_base[1], "turn": turn,
                         "state": d["thread_state"], "depth": d["thread.depth"],
                         "turns": d["thread.turns"], "holding": float(s.holding)})
        return s

    def tip_error(self) -> np.ndarray:
        d = self.cell.diagnostics()
        return np.array([d["hole.x"] - d["bolt.tip_x"], d["hole.y"] - d["bolt.tip_y"], 0.0])

    def center_over_hole(self) -> None:
        """Put the bolt tip over the hole: seed 001's visually guided fine motion, here with the
        ground-truth tip and hole positions."""
        for _ in range(60):
            self.cycle(force=None, world=np.clip(0.3 * self.tip_error(), -5e-4, 5e-4))

    def approach(self, guided: bool = True) -> ArmState:
        for _ in range(300):
            steer = np.clip(0.3 * self.tip_error(), -5e-4, 5e-4) if guided else None
            s = self.cycle(force=None, dz=2e-4, world=steer)  # 10 mm/s along approach
            if s.wrench[2] < -1.0:
                return s
        raise AssertionError("no contact within 60 mm")

    def hold(self, cycles: int, force: float = PUSH) -> ArmState:
        s = self.cell.state(B)
        for _ in range(cycles):
            s = self.cycle(force=force)
        return s

    def regrasp(self, back: float) -> None:
        """At the wrist limit: ease the push (else the compliant hand springs forward by F/k
        when it lets go), open, turn back by `back` rad, close, push again."""
        self.hold(15, force=-0.5)
        self.cell.open_gripper(B)
        n = int(round(abs(back) / (2 * RATE * self.cell.control_period)))
        for _ in range(n):
            self.cycle(turn=np.sign(back) * 2 * RATE * self.cell.control_period, force=None)
        self.cell.close_gripper(B)
        assert self.cell.state(B).holding
        self.hold(15)

    def turn(self, direction: float, until: callable, max_cycles: int = 2000,  # type: ignore[valid-type]
             back: float = np.radians(250.0)) -> int:
        """Turn (+1 clockwise) holding the push, regrasping at the wrist limit, until `until()`."""
        lo, hi = self.cell.state(B).wrist_limits
        for k in range(max_cycles):
            s = self.cell.state(B)
            if direction > 0 and s.wrist_angle > hi - 0.15:
                self.regrasp(-back)
            elif direction < 0 and s.wrist_angle < lo + 0.15:
                self.regrasp(back)
            self.cycle(turn=direction * RATE * self.cell.control_period)
            if until():
                return k
        raise AssertionError("turning did not reach its goal")


def start(cell: PyBulletCell, scenario: Scenario, seed: int = 3) -> Driver:
    cell.reset(scenario, seed)
    drv = Driver(cell)
    drv.center_over_hole()
    drv.approach()
    drv.hold(25)
    return drv


def impulses(fz: np.ndarray, jump: float = 1.0, window: int = 3) -> list[int]:
    """Cycles where the axial force jumps up (the bolt drops away from the push) by > jump."""
    out: list[int] = []
    for k in range(window, len(fz)):
        if fz[k] - fz[k - window] > jump and (not out or k - out[-1] > 10):
            out.append(k)
    return out


@dataclass
class ScrewRun:
    notch_log: list[dict[str, float]]
    screw_log: list[dict[str, float]]
    samples: list[tuple[float, float]]  # (turns, depth) at the push force, before each regrasp
    seat_log: list[dict[str, float]]


@pytest.fixture(scope="module")
def screw_run(cell: PyBulletCell) -> ScrewRun:
    drv = start(cell, load_scenario("default"))
    # Notch find: counterclockwise on the thread start, as far as the wrist allows.
    mark = len(drv.log)
    lo = cell.state(B).wrist_limits[0]
    while cell.state(B).wrist_angle > lo + 0.05:
        drv.cycle(turn=-RATE * cell.control_period)
    notch_log = drv.log[mark:]
    # Screw in: clockwise until the thread has engaged and turned several times.
    mark = len(drv.log)
    samples: list[tuple[float, float]] = []
    original = drv.regrasp

    def regrasp_and_sample(back: float) -> None:
        d = cell.diagnostics()
        if d["thread_state"] == 2.0:
            samples.append((d["thread.turns"], d["thread.depth"]))
        original(back)

    drv.regrasp = regrasp_and_sample  # type: ignore[method-assign]
    drv.turn(+1.0, lambda: cell.diagnostics()["thread_state"] == 4.0 or len(samples) >= 4)
    screw_log = drv.log[mark:]
    mark = len(drv.log)
    drv.regrasp = original  # type: ignore[method-assign]
    drv.turn(+1.0, lambda: cell.diagnostics()["thread_state"] == 4.0)
    # Keep turning: the pushed bolt may touch the face a little before its helix gets there.
    seated_at = len(drv.log)
    drv.turn(+1.0, lambda: cell.state(B).wrench[5] < -0.3 or len(drv.log) - seated_at > 300)
    for _ in range(5):
        drv.cycle(turn=RATE * cell.control_period)
    return ScrewRun(notch_log, screw_log, samples, drv.log[mark:])


def test_counterclockwise_on_the_start_gives_one_axial_impulse_per_turn(
        screw_run: ScrewRun) -> None:
    log = screw_run.notch_log
    fz = np.array([r["fz"] for r in log])
    turns = np.array([r["turns"] for r in log])
    found = impulses(fz)
    # The wrist turns less than a turn (+-150 deg): exactly one impulse in that range ...
    assert 0.4 < turns[0] - turns[-1] < 1.0
    assert len(found) == 1
    # ... where the bolt passes the thread start (whole turns of the thread angle) ...
    k = found[0]
    assert abs(turns[k] - np.round(turns[k])) < 0.05
    # ... and drops into it: deeper at once, by a good part of the 3 mm pitch.
    depth = np.array([r["depth"] for r in log])
    assert depth[min(k + 5, len(depth) - 1)] - depth[max(k - 6, 0)] > 1e-3
    assert all(r["state"] == 1.0 for r in log)  # it stays on the start, never engages


def test_engaged_bolt_advances_one_pitch_per_clockwise_turn(screw_run: ScrewRun) -> None:
    samples = np.array(screw_run.samples)
    assert len(samples) >= 3  # regrasps: the wrist range is shorter than a turn
    turns = samples[-1, 0] - samples[0, 0]
    advance = samples[-1, 1] - samples[0, 1]
    assert turns >= 1.5
    assert advance / turns == pytest.approx(0.003, rel=0.05)  # the bolt's pitch, 3 mm


def test_contact_forces_while_screwing_are_of_the_papers_order(screw_run: ScrewRun) -> None:
    engaged = [r for r in screw_run.screw_log if r["state"] == 2.0 and r["turn"] > 0]
    fz = np.array([r["fz"] for r in engaged])
    assert np.median(fz) == pytest.approx(PUSH, abs=1.0)
    cross = np.hypot([r["fbx"] for r in engaged], [r["fby"] for r in engaged])
    assert np.percentile(cross, 95) < 10.0


def test_seating_gives_a_torque_impulse_about_the_approach_axis(screw_run: ScrewRun) -> None:
    before = np.array([r["tz"] for r in screw_run.screw_log if r["state"] == 2.0])
    after = np.array([r["tz"] for r in screw_run.seat_log if r["state"] == 4.0])
    assert len(after) > 5
    typical = np.percentile(np.abs(before), 95)
    # Turning clockwise (+Z) against the seated head makes the torque about Z negative.
    assert after.min() < -3.0 * typical
    assert after.min() < -0.1


def test_pushing_on_the_block_face_follows_the_sign_convention(cell: PyBulletCell) -> None:
    # The block 12 mm off its place: the bolt lands on the face, not in the hole.
    cell.reset(Scenario("face", "screw", {"block_position_error_mm": 12.0}), 5)
    drv = Driver(cell)
    drv.approach(guided=False)
    forces, nut = [], []
    for extra in (0.0, 1e-3, 2e-3):  # further along +Z (approach), into the face
        for _ in range(5):
            drv.cycle(force=None, dz=extra / 5)
        for _ in range(25):
            drv.cycle(force=None)
        forces.append(cell.state(B).wrench[2])
        nut.append(cell.state("nut_hand").wrench[2])
    f0, f1, f2 = forces
    assert f2 < f1 < f0 < -0.5  # more penetration along +Z: a more negative Z force
    assert 2.0 < -(f2 - f0) < 20.0  # a few N per mm of command: a compliant arm
    assert -40.0 < f2 < -2.0  # the papers' order of contact force
    # The nut-hand (also facing down) is pushed along its +Z: the same force, opposite sign.
    assert nut[2] == pytest.approx(-f2, rel=0.2)
    for _ in range(15):
        drv.cycle(force=None, dz=-3e-4)  # back off 4.5 mm
    assert cell.state(B).wrench[2] > -0.3


def cross_force_while_screwing(cell: PyBulletCell, scenario: str) -> np.ndarray:
    """(wrist angle, base-frame Fx, Fy) over one grasp's clockwise turn, thread engaged."""
    drv = start(cell, load_scenario(scenario), seed=2)
    lo, hi = cell.state(B).wrist_limits
    while cell.state(B).wrist_angle > lo + 0.1 and cell.diagnostics()["thread.turns"] > -0.05:
        drv.cycle(turn=-RATE * cell.control_period)  # past the notch
    rows = []
    while cell.state(B).wrist_angle < hi - 0.1:
        drv.cycle(turn=RATE * cell.control_period)
        r = drv.log[-1]
        if r["state"] == 2.0:
            rows.append((r["wrist"], r["fbx"], r["fby"]))
    return np.array(rows)


def test_an_off_centre_grasp_gives_a_cross_force_turning_with_the_hand(
        cell: PyBulletCell) -> None:
    small = cross_force_while_screwing(cell, "offset_05mm")
    large = cross_force_while_screwing(cell, "offset_2mm")
    assert len(small) > 50 and len(large) > 50
    assert large[-1, 0] - large[0, 0] > np.radians(150.0)

    def fit(rows: np.ndarray) -> tuple[float, float, float]:
        """Least squares Fx + i Fy = c + A e^(i theta) + B e^(-i theta): (|A|, |B|, R^2).
        The tool's approach axis points down, so a force fixed in the tool frame turns the
        other way in the base frame: B, once per turn of the wrist."""
        th, z = rows[:, 0], rows[:, 1] + 1j * rows[:, 2]
        basis = np.column_stack([np.ones_like(th), np.exp(1j * th), np.exp(-1j * th)])
        coef, *_ = np.linalg.lstsq(basis, z, rcond=None)
        r2 = 1.0 - np.sum(np.abs(z - basis @ coef) ** 2) / np.sum(np.abs(z - z.mean()) ** 2)
        return float(abs(coef[1])), float(abs(coef[2])), float(r2)

    against_large, amp_large, r2_large = fit(large)
    against_small, amp_small, _ = fit(small)
    # In the base frame the cross force of the 2 mm offset turns once per turn of the hand,
    # with it (a drift, or a force turning the other way, would not fit B alone), and it is
    # larger than for 0.5 mm.
    assert r2_large > 0.8
    assert amp_large > 5.0 * against_large and amp_small > 3.0 * against_small
    assert amp_large > 2.0 * amp_small
    assert 0.3 < amp_large < 10.0  # N: a cross force of the papers' order
