"""The interpreter's semantics as a skill's author meets them: what a subtask does, how it ends,
and what the run says when it fails. On the real cell where it can show them; on a kinematic
stand-in (the runtime's Cell interface, no PyBullet) for the re-grasp loops, whose real-cell
versions would need a bolt in its thread, and for a wrench of an exact size."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skilllang.cell.api import ArmState, BodyPose, SafetyLimits, Scenario, VisualShape
from skilllang.compile import compile_file
from skilllang.runtime import RunOptions, fuzzy_laws, run_program

WRIST = (math.radians(-150.0), math.radians(150.0))


class KinematicCell:
    """Arms that go exactly where they are commanded, with no load on their sensors; a gripper
    that holds its part while closed (and grasps again when it closes). Every commanded tool
    turn per cycle is noted in `turns` (rad)."""

    control_period = 0.02
    safety = SafetyLimits(max_force=60.0, max_torque=3.0, max_tool_speed=0.25,
                          max_tool_turn_speed=2.0 * math.pi)
    arms = ("bolt_hand", "nut_hand")

    def __init__(self, wrist: float = 0.0, load: tuple[float, ...] = (0.0,) * 6) -> None:
        self.start_wrist = wrist
        self.load = np.array(load, dtype=float)  # the wrench every sensor reads
        self.turns: list[float] = []

    def reset(self, scenario: Scenario, seed: int) -> None:
        self.t = 0.0
        self.steps = 0
        self.pos = {a: np.zeros(3) for a in self.arms}
        self.wrist = {a: self.start_wrist for a in self.arms}
        self.closed = {a: True for a in self.arms}
        self._turn = {a: 0.0 for a in self.arms}

    def state(self, arm: str) -> ArmState:
        return ArmState(wrench=self.load.copy(), tool_position=self.pos[arm].copy(),
                        tool_rotation=np.eye(3), shoulder_wrist_distance=0.4,
                        wrist_angle=self.wrist[arm], wrist_limits=WRIST,
                        gripper_closed=self.closed[arm], holding=self.closed[arm])

    def command(self, arm: str, translation: np.ndarray, rotation: np.ndarray,
                frame: str = "tool") -> None:
        self.pos[arm] = self.pos[arm] + np.asarray(translation, dtype=float)
        self._turn[arm] += float(rotation[2])

    def open_gripper(self, arm: str) -> None:
        self.closed[arm] = False

    def close_gripper(self, arm: str) -> None:
        self.closed[arm] = True

    def tare(self, arm: str) -> None:
        pass

    def step(self) -> None:
        for arm in self.arms:
            self.turns.append(self._turn[arm])
            self.wrist[arm] = float(np.clip(self.wrist[arm] + self._turn[arm], *WRIST))
            self._turn[arm] = 0.0
        self.t += self.control_period
        self.steps += 1

    def stop(self) -> None:
        pass

    def time(self) -> float:
        return self.t

    def visual_shapes(self) -> list[VisualShape]:
        return []

    def body_poses(self) -> dict[str, BodyPose]:
        return {}

    def diagnostics(self) -> dict[str, float]:
        return {}

    def physics_steps(self) -> int:
        return self.steps

    def close(self) -> None:
        pass


def run_text(tmp_path: Path, text: str, cell: KinematicCell | None = None, **options):
    """The skill `text` run once, on `cell` (a stand-in) or else on the real cell's default
    scenario."""
    path = tmp_path / "s.skill"
    path.write_text(text)
    program = compile_file(path)
    if cell is not None:
        return run_program(program, cell, Scenario("kinematic", "screw"),
                           RunOptions(practice=1, **options), fuzzy_laws(program)), cell
    from skilllang.cell import PyBulletCell, named_scenario

    with PyBulletCell() as real:
        return run_program(program, real, named_scenario("default"),
                           RunOptions(practice=1, **options), fuzzy_laws(program)), real


def test_a_fast_screw_in_turns_back_within_the_cells_turn_speed(tmp_path) -> None:
    # three times 130 deg/s is over the cell's 360 deg/s: the re-grasp's turn back used to trip
    # the speed limit, blamed on "the phase's own motion", which the skill never asked for
    result, cell = run_text(tmp_path, """skill fast
task t
    screw_in bolt_hand speed 130 deg/s regrasp margin 5 deg
        until |rotation(bolt_hand)| > 400 deg as turned
main t
""", KinematicCell())
    assert result.success, result.cause
    assert result.practice[0].regrasps >= 1
    assert max(abs(u) for u in cell.turns) <= cell.safety.max_tool_turn_speed * 0.02


def test_a_slow_move_that_times_out_says_how_far_it_got(tmp_path) -> None:
    # it said "time-out after 1.0 s with nothing to end it (no 'for' and no guard)": a move
    # ends itself when its offset is covered; this one was only too slow for the time-out
    result, _ = run_text(tmp_path, """skill slow
task t
    move bolt_hand by z 7 mm speed 2 mm/s
main t
""", max_phase_time=1.0)
    assert not result.success
    assert result.cause.endswith("time-out after 1.0 s before the move covered its 7 mm "
                                 "(2 mm so far, at 2 mm/s)"), result.cause


def test_a_slow_rotation_that_times_out_says_how_far_it_got(tmp_path) -> None:
    result, _ = run_text(tmp_path, """skill slow
task t
    rotate bolt_hand by -90 deg speed 30 deg/s
main t
""", max_phase_time=1.0)
    assert not result.success
    assert result.cause.endswith("time-out after 1.0 s before the rotation covered its 90 deg "
                                 "(30 deg so far, at 30 deg/s)"), result.cause


def test_a_phase_a_terminate_guard_could_end_times_out_without_a_guard_firing(tmp_path) -> None:
    result, _ = run_text(tmp_path, """skill wait_seat
task t
    hold bolt_hand
    terminate on force(bolt_hand, z) < -5 N as seated
main t
""", max_phase_time=1.0)
    assert not result.success
    assert result.cause.endswith("time-out after 1.0 s without a guard firing"), result.cause


def test_a_guard_on_a_length_or_an_angle_is_described_in_the_units_it_is_written_in(
        tmp_path) -> None:
    # the cause read "fail guard 'no_notch' fired (rotation.bolt_hand abs> 6.98132)" for a
    # guard written `|rotation(bolt_hand)| > 400 deg` (and travel in m for one written in mm)
    result, _ = run_text(tmp_path, """skill units
task t
    move bolt_hand by x 10 mm speed 10 mm/s
        until travel(bolt_hand) > 2 mm as went
    rotate bolt_hand by 90 deg speed 90 deg/s
        fail if |rotation(bolt_hand)| > 40 deg as no_notch
main t
""")
    events = [e.message for e in result.practice[0].events]
    assert any(m.endswith("travel(bolt_hand) > 2 mm") for m in events), events
    assert result.cause.endswith("fail guard 'no_notch' fired (|rotation(bolt_hand)| > 40 deg)"
                                 ), result.cause


def test_a_force_just_over_the_limit_is_printed_so_that_it_is_over(tmp_path) -> None:
    # the cause read "force limit: bolt_hand |F| = 60.0 N > 60.0 N"
    text = "skill f\ntask t\n    hold bolt_hand for 1 s\nmain t\n"
    result, _ = run_text(tmp_path, text, KinematicCell(load=(60.04, 0, 0, 0, 0, 0)))
    assert result.cause.endswith("force limit: bolt_hand |F| = 60.04 N > 60.00 N"), result.cause
    result, _ = run_text(tmp_path, text, KinematicCell(load=(0, 0, 0, 0, 0, 3.0004)))
    assert result.cause.endswith("torque limit: bolt_hand |M| = 3.0004 N*m > 3.0000 N*m"), \
        result.cause


def test_a_screw_in_after_a_rotation_does_not_take_the_rotation_for_its_own_turn(
        tmp_path) -> None:
    # the second screw_in starts at -146 deg, turning clockwise towards +150: nowhere near its
    # limit. Its first cycle took the rotate's -166 deg for its wrist velocity, saw itself
    # turning towards -150 and re-grasped at once, turning back into that limit.
    result, _ = run_text(tmp_path, """skill after_rotate
task t
    screw_in bolt_hand speed 60 deg/s regrasp margin 5 deg
        until |rotation(bolt_hand)| > 20 deg as a
    rotate bolt_hand by -166 deg speed 90 deg/s
    screw_in bolt_hand speed 60 deg/s regrasp margin 5 deg
        until |rotation(bolt_hand)| > 20 deg as b
main t
""", KinematicCell())
    step = result.practice[0]
    assert step.success, step.cause
    assert step.regrasps == 0, [e.message for e in step.events]


def bounded(cycles: int):
    """A stop_requested that stops a run that would go on for ever (a regression) after
    `cycles` control cycles: the run then raises RunInterrupted."""
    polls = iter(range(cycles))
    return lambda: next(polls, None) is None


def test_a_regrasp_margin_that_leaves_no_room_to_turn_back_fails_at_once(tmp_path) -> None:
    # 160 deg before each limit of a 300 deg wrist: the open hand turned back past the other
    # limit, and then re-grasped again and again
    from skilllang.runtime import RunInterrupted

    try:
        result, _ = run_text(tmp_path, """skill wide
task t
    screw_in bolt_hand speed 60 deg/s regrasp margin 160 deg
        until |rotation(bolt_hand)| > 700 deg as turned
main t
""", KinematicCell(), stop_requested=bounded(5000))
    except RunInterrupted:
        raise AssertionError("the run went on re-grasping") from None
    step = result.practice[0]
    assert not step.success and step.regrasps == 0
    assert step.cause.endswith(
        "bolt_hand cannot re-grasp: a regrasp margin of 160 deg leaves no room to turn back "
        "within its wrist's -150 to 150 deg (the margin must be under a third of that range, "
        "100 deg)"), step.cause


def test_a_fail_after_ends_a_phase_that_does_nothing_but_re_grasp(tmp_path) -> None:
    # turning back by 1 deg, each grasp turns about 1 deg: the next re-grasp starts before the
    # guards' quiet time after the last is over, so the guards never ran and `fail after 3 s`
    # never fired (the run went on for ever)
    from skilllang.runtime import RunInterrupted

    try:
        result, _ = run_text(tmp_path, """skill short_back
task t
    screw_in bolt_hand speed 60 deg/s regrasp margin 5 deg back 1 deg
        until |rotation(bolt_hand)| > 700 deg as turned
        fail after 5 s as too_slow
main t
""", KinematicCell(), stop_requested=bounded(5000))
    except RunInterrupted:
        raise AssertionError("the run went on re-grasping past its fail after") from None
    step = result.practice[0]
    assert not step.success and step.regrasps > 0
    assert step.cause.endswith("fail guard 'too_slow' fired (time-out 5 s)"), step.cause
    assert step.sim_time_s < 5.1


def test_an_until_after_ends_a_phase_that_does_nothing_but_re_grasp(tmp_path) -> None:
    # the re-grasp pause let only a `fail after` through: `until after 5 s` never fired and the
    # run went on re-grasping; it ends the phase once the hand holds its part again
    from skilllang.runtime import RunInterrupted

    try:
        result, _ = run_text(tmp_path, """skill short_back
task t
    screw_in bolt_hand speed 60 deg/s regrasp margin 5 deg back 1 deg
        until after 5 s as enough
main t
""", KinematicCell(), stop_requested=bounded(5000))
    except RunInterrupted:
        raise AssertionError("the run went on re-grasping past its until after") from None
    step = result.practice[0]
    assert step.success and step.regrasps > 0, step.cause
    assert [e.label for e in step.events][-1] == "enough"
    # at most one re-grasp after 5 s: 0.76 s here (open 0.2 s, back 1 deg, lower to within
    # 0.1 mm, close 0.2 s)
    assert 5.0 <= step.sim_time_s < 5.8, [(round(e.time, 2), e.message) for e in step.events][-6:]


def test_progress_reports_the_force_error_per_axis_and_numbers_steps_as_the_table(
        tmp_path, capsys) -> None:
    # a norm over x, y and z read 1.18 N all through a hold whose z loop held 0.2 N: the
    # uncontrolled cross force was most of it; and the line said "practice 1/1" for step 0
    import sys

    from skilllang.cli.run_commands import ProgressLine

    path = tmp_path / "s.skill"
    path.write_text("skill p\ntask t\n    hold bolt_hand for 0.2 s\nmain t\n")
    program = compile_file(path)
    cell = KinematicCell(load=(0.3, -0.4, 1.2, 0.0, 0.0, 0.0))
    seen = []
    run_program(program, cell, Scenario("kinematic", "screw"),
                RunOptions(practice=1, progress_every=1), fuzzy_laws(program),
                on_progress=seen.append)
    assert seen and all(p.force_error == pytest.approx((0.3, 0.4, 1.2)) for p in seen)
    line = ProgressLine(total=2, enabled=True, columns=120)  # wide enough for all of it
    line(seen[-1])
    sys.stderr.flush()
    err = capsys.readouterr().err
    assert "step 0 (1 of 2) [" in err and "F err x/y/z =  0.30/ 0.40/ 1.20 N" in err
