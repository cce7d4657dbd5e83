"""Unit tests of the subtasks' nominal motions (spiral, straight moves, wrist limit)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from skilllang.runtime.interpreter import carried_check
from skilllang.runtime.motion import (
    AdvanceCheck,
    near_wrist_limit,
    spiral_angle,
    spiral_arc_length,
    spiral_increment,
    spiral_point,
    spiral_radius,
    straight_increment,
)


@given(st.floats(1e-5, 0.05), st.floats(1e-4, 0.01))
def test_spiral_angle_inverts_the_arc_length(distance: float, pitch: float) -> None:
    theta = spiral_angle(distance, pitch)
    assert spiral_arc_length(theta, pitch) == pytest.approx(distance, rel=1e-9, abs=1e-12)


def test_spiral_walks_at_constant_path_speed() -> None:
    speed, pitch, dt = 0.002, 0.0005, 0.02
    steps = [np.linalg.norm(spiral_increment(k * dt, dt, speed, pitch)[:2]) for k in range(500)]
    # chords of a curve are at most the arc: close to speed*dt once the curvature is small
    assert max(steps) <= speed * dt * (1 + 1e-9)
    assert np.mean(steps[50:]) == pytest.approx(speed * dt, rel=1e-3)


def test_spiral_radius_grows_one_pitch_per_turn() -> None:
    pitch = 0.001
    # after the angle advances 2*pi the radius grows by one pitch
    d1 = spiral_arc_length(4 * math.pi, pitch)
    d2 = spiral_arc_length(6 * math.pi, pitch)
    assert spiral_radius(d2, 1.0, pitch) - spiral_radius(d1, 1.0, pitch) == pytest.approx(pitch)


def test_spiral_starts_at_the_centre_and_increments_add_up() -> None:
    speed, pitch, dt = 0.003, 0.0008, 0.02
    assert np.allclose(spiral_point(0.0, speed, pitch), 0.0)
    total = sum(spiral_increment(k * dt, dt, speed, pitch) for k in range(300))
    assert np.allclose(total[:2], spiral_point(300 * dt, speed, pitch), atol=1e-12)
    assert total[2] == 0.0


def test_straight_move_ends_exactly_at_its_offset() -> None:
    offset = np.array([0.01, 0.0, -0.005])
    done, total = 0.0, np.zeros(3)
    for _ in range(1000):
        inc, done = straight_increment(offset, done, 0.0007)
        total += inc
    assert np.allclose(total, offset, atol=1e-12)
    inc, _ = straight_increment(offset, done, 0.0007)
    assert not inc.any()


def test_wrist_limit_only_in_the_direction_of_turning() -> None:
    limits, margin = (-2.0, 2.0), 0.1
    assert near_wrist_limit(1.95, +0.01, limits, margin)
    assert not near_wrist_limit(1.95, -0.01, limits, margin)
    assert near_wrist_limit(-1.95, -0.01, limits, margin)
    assert not near_wrist_limit(0.0, +0.01, limits, margin)
    assert not near_wrist_limit(1.99, 0.0, limits, margin)


def screw_checks(check: AdvanceCheck, advance_per_turn: float, shake: float = 0.0,
                 turns: float = 3.3) -> list[tuple[float, float, float] | None]:
    """The check's answers for a hand turning 60 deg/s (1.2 deg per 20 ms cycle) with its
    approach axis down, advancing `advance_per_turn` and shaking `shake` m at 7.5 Hz along it."""
    step = math.radians(1.2)
    approach = np.array([0.0, 0.0, -1.0])
    out = []
    for k in range(round(turns * 2.0 * math.pi / step)):
        z = -advance_per_turn * k * step / (2.0 * math.pi) + shake * math.sin(
            2.0 * math.pi * 7.5 * 0.02 * k + 0.3)
        answer = check.update(np.array([0.1, 0.0, z]), approach, step)
        if k > 0 and check.turned == 0.0:  # a half-turn check happened this cycle
            out.append(answer)
    return out


def test_the_thread_check_passes_a_bolt_in_its_thread_and_stops_one_that_does_not_advance(
) -> None:
    pitch = 0.003
    assert screw_checks(AdvanceCheck(pitch), pitch) == [None] * 6  # every half turn
    first = screw_checks(AdvanceCheck(pitch), 0.1 * pitch)[0]
    assert first is not None
    turned, advanced, wanted = first
    assert turned == pytest.approx(math.pi, abs=0.03)
    # the 0.5 s means of angle and position lag alike: their ratio is the hand's
    assert advanced == pytest.approx(0.1 * pitch * turned / (2 * math.pi), rel=1e-9)
    assert wanted == pytest.approx(0.5 * pitch * turned / (2 * math.pi))


def test_the_thread_check_is_not_fooled_by_a_hand_shaking_along_its_axis() -> None:
    """3 mm of shake at 7.5 Hz (0.5 N of sensor noise shook the bolt-hand so): sampled once
    per check it reads as the bolt stepping back; averaged over 0.5 s it does not."""
    pitch = 0.003
    single = screw_checks(AdvanceCheck(pitch, smoothing=1), pitch, shake=0.003)
    assert any(answer is not None for answer in single)
    assert screw_checks(AdvanceCheck(pitch), pitch, shake=0.003) == [None] * 6


def test_short_grasp_segments_are_not_under_read() -> None:
    """Re-grasps every 20 cycles (24 deg), the hand closing up to 1.5 mm off where it let go:
    a bolt advancing one pitch per turn passes, one advancing a third of it does not."""
    approach, step = np.array([0.0, 0.0, -1.0]), math.radians(1.2)
    rng = np.random.default_rng(3)
    for per_turn, fails in ((0.003, False), (0.001, True)):
        check, angle, answers = AdvanceCheck(0.003), 0.0, []
        for _ in range(60):
            check.release()
            offset = rng.uniform(-0.0015, 0.0015)
            for _ in range(20):
                z = -per_turn * angle / (2 * math.pi) + offset
                answers.append(check.update(np.array([0.0, 0.0, z]), approach, step))
                angle += step
        assert any(a is not None for a in answers) == fails, per_turn


def test_the_smoothing_is_at_least_one_cycle() -> None:
    with pytest.raises(ValueError, match="at least one cycle"):
        AdvanceCheck(0.003, smoothing=0)


def test_a_release_forgets_where_the_hand_was() -> None:
    check = AdvanceCheck(0.003, smoothing=1)
    approach = np.array([0.0, 0.0, -1.0])
    check.update(np.array([0.0, 0.0, 0.0]), approach, 0.1)
    check.update(np.array([0.0, 0.0, -0.001]), approach, 0.1)
    check.release()  # the open hand lifts 5 mm and comes back lower: not the part's advance
    check.update(np.array([0.0, 0.0, 0.004]), approach, 0.1)
    assert check.advanced == pytest.approx(0.001) and check.turned == pytest.approx(0.1)


def test_before_release_checks_a_quarter_turn_or_more_and_carries_a_shorter_one() -> None:
    """A hand about to let go checks the turn since the last check: a bolt turned a quarter
    turn without advancing is stopped there, before it is let go of; a shorter turn is left to
    the next check, and a bolt that advanced its pitch passes."""
    approach, step = np.array([0.0, 0.0, -1.0]), math.radians(1.2)

    def turned_by(per_turn: float, cycles: int) -> AdvanceCheck:
        check, angle = AdvanceCheck(0.003), 0.0
        for _ in range(cycles):
            check.update(np.array([0.0, 0.0, -per_turn * angle / (2 * math.pi)]), approach, step)
            angle += step
        return check

    stuck = turned_by(0.0, 100)  # 119 deg: under the half turn of the regular check
    assert stuck.turned > 0.5 * math.pi
    short = stuck.before_release()
    assert short is not None and short[1] == pytest.approx(0.0, abs=1e-12)
    assert short[2] == pytest.approx(0.5 * 0.003 * short[0] / (2 * math.pi))
    assert stuck.turned == 0.0  # checked: the next segment starts a new count
    threaded = turned_by(0.003, 100)
    assert threaded.before_release() is None and threaded.turned == 0.0
    brief = turned_by(0.0, 50)  # 59 deg: too short to judge, carried over
    kept = brief.turned
    assert brief.before_release() is None and brief.turned == kept > 0.0


@pytest.mark.parametrize("advanced, want, expected", [
    (0.42e-3, 0.75e-3, ("0.42", "0.75")),  # apart at two decimals: as before
    (0.6984e-3, 0.7e-3, ("0.698", "0.700")),  # read "advanced 0.70 mm ... needs 0.70 mm"
    (0.69996e-3, 0.7e-3, ("0.69996", "0.70000")),  # ".4f" rounds it up to 0.7000
])
def test_a_shortfall_is_printed_with_the_decimals_that_show_it(advanced: float, want: float,
                                                              expected: tuple[str, str]) -> None:
    from skilllang.runtime.interpreter import shortfall_mm

    assert shortfall_mm(advanced, want) == expected


def _arm_state(position, rotation, holding: bool = True):
    from skilllang.cell.api import ArmState

    return ArmState(np.zeros(6), np.asarray(position, dtype=float), np.asarray(rotation),
                    0.6, 0.0, (-2.6, 2.6), True, holding)


def test_a_regrasp_returns_to_where_it_let_go_on_the_other_hands_part() -> None:
    """The nut-hand springs up 3 mm and turns 10 deg while the bolt-hand is open: the bolt-hand
    goes back to the same place on the part, not to the same place in the base frame."""
    from skilllang.runtime.interpreter import point_on_counterpart, regrasp_target

    c, s = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    turned = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    bolt = _arm_state([0.20, 0.01, 0.22], np.eye(3))
    nut = _arm_state([0.25, 0.05, 0.20], np.eye(3))
    on = point_on_counterpart("bolt_hand", {"bolt_hand": bolt, "nut_hand": nut})
    assert on is not None and on[0] == "nut_hand"
    released_at = bolt.tool_position.copy()
    moved = _arm_state([0.25, 0.05, 0.203], turned)
    target = regrasp_target(released_at, on, {"bolt_hand": bolt, "nut_hand": moved})
    want = moved.tool_position + turned @ (released_at - nut.tool_position)
    np.testing.assert_allclose(target, want, atol=1e-12)
    assert target[2] == pytest.approx(0.223)
    # the other hand let go of its part meanwhile, or no other hand held one: the base frame
    gone = _arm_state([0.25, 0.05, 0.203], turned, holding=False)
    np.testing.assert_array_equal(
        regrasp_target(released_at, on, {"bolt_hand": bolt, "nut_hand": gone}), released_at)
    assert point_on_counterpart("bolt_hand", {"bolt_hand": bolt, "nut_hand": gone}) is None
    np.testing.assert_array_equal(regrasp_target(released_at, None, {"bolt_hand": bolt}),
                                  released_at)


def test_a_screw_in_goes_on_with_the_thread_check_of_the_same_pitch_only() -> None:
    """A hand turning on from one screw_in into the next keeps its check (its means, the turn
    since its last verdict); a screw_in of another pitch, or none, does not take it over."""
    check = AdvanceCheck(0.003)
    check.update(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0)
    assert carried_check(check, 0.003) is check
    assert carried_check(check, 0.002) is None
    assert carried_check(check, None) is None
    assert carried_check(None, 0.003) is None
