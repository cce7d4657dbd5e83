"""Unit tests of guards: comparisons, impulses over a window, time-outs and the jam detector."""

from __future__ import annotations

import pytest

from skilllang.compile.program import Guard, SignalRef
from skilllang.runtime.guards import (
    GuardMonitor,
    compare,
    impulse_fires,
    impulse_jump,
    mean_fires,
    stalled,
    window_cycles,
)

FZ = SignalRef("force", "bolt_hand", "z")
TZ = SignalRef("torque", "bolt_hand", "z")


@pytest.mark.parametrize(
    ("value", "op", "limit", "expected"),
    [(-3.0, "<", -2.0, True), (-2.0, "<", -2.0, False), (-2.0, "<=", -2.0, True),
     (1.0, ">", 0.5, True), (0.5, ">=", 0.5, True), (-4.0, "abs>", 3.0, True),
     (0.2, "abs<", 0.5, True), (-0.6, "abs<", 0.5, False)],
)
def test_compare(value: float, op: str, limit: float, expected: bool) -> None:
    assert compare(value, op, limit) is expected  # type: ignore[arg-type]


def test_unknown_comparison_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown comparison"):
        compare(1.0, "==", 1.0)  # type: ignore[arg-type]


def test_impulse_needs_a_full_window() -> None:
    assert window_cycles(0.1, 0.02) == 5
    assert window_cycles(0.001, 0.02) == 1
    hist = [0.0, 0.0, 3.0]
    assert impulse_jump(hist) == 3.0
    assert not impulse_fires(hist, 5, "abs>", 1.0)  # only 3 of 6 samples yet
    assert impulse_fires([0.0] * 5 + [3.0], 5, "abs>", 1.0)
    assert not impulse_fires([0.0] * 5 + [3.0], 5, "<", -1.0)  # signed: a rise is not a drop
    assert impulse_fires([3.0] + [0.0] * 5, 5, "<", -1.0)


def test_monitor_impulse_fires_on_a_jump_not_on_a_slow_ramp() -> None:
    g = Guard("impulse", TZ, "abs>", 0.3, window=0.1, label="seated")
    mon = GuardMonitor((g,), 0.02)
    ramp = [0.01 * k for k in range(100)]  # 0.05 N*m per window: below 0.3
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in ramp)
    fired = [mon.check(lambda ref: 2.0, 0.0) for _ in range(1)]
    assert fired[0] is g


def test_a_sustained_threshold_ignores_a_spike_shorter_than_its_duration() -> None:
    g = Guard("threshold", FZ, "abs>", 2.0, window=0.1, label="in_hole")  # 0.1 s = 6 samples
    mon = GuardMonitor((g,), 0.02)
    spike = [0.0, 0.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.0]  # above 2 N for 5 samples: too short
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in spike)
    fired = [mon.check(lambda ref: -3.0, 0.0) for _ in range(6)]  # |F| > 2 for 6 samples
    assert fired == [None] * 5 + [g]
    # the same guard without a duration fires on the spike's first sample
    once = GuardMonitor((Guard("threshold", FZ, "abs>", 2.0),), 0.02)
    assert [once.check(lambda ref, v=v: v, 0.0) is not None for v in spike[:3]] == [
        False, False, True]


def test_a_mean_needs_a_full_window_and_compares_the_average() -> None:
    assert not mean_fires([0.0, 0.0], 3, ">", -1.0)  # 2 of 3 cycles yet
    assert mean_fires([-3.0, 0.0, 0.0], 3, ">", -1.5)  # mean -1
    assert not mean_fires([-3.0, -3.0, 0.0], 3, ">", -1.5)  # mean -2
    assert mean_fires([-3.0, -3.0, 0.0], 3, "abs>", 1.5)  # |mean| 2
    assert not mean_fires([3.0, -3.0, 0.0], 3, "abs>", 0.5)  # |mean| 0: a swing averages out


def test_a_mean_ignores_noise_and_a_swing_of_its_window_but_fires_on_a_lasting_change() -> None:
    """`mean force(bolt_hand, z) > -2 N within 0.12 s`: 6 cycles of 20 ms. A contact pressed at
    -3 N that swings by 2.5 N each way with a period of 6 cycles goes above -2 N for two cycles
    in every period (a plain threshold would fire on it), and so do single noisy reads; the
    contact unloading to -0.5 N for good fires it within the window."""
    g = Guard("mean", FZ, ">", -2.0, window=0.12, label="notch")
    mon = GuardMonitor((g,), 0.02)
    swing = [-3.0 + 2.5 * s for s in (0.0, 0.87, 0.87, 0.0, -0.87, -0.87)] * 10
    assert sum(v > -2.0 for v in swing) == 20
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in swing)
    noisy = [-3.0, -1.2, -3.4, -2.9, -3.3, -3.1, -1.6, -3.5, -3.2, -2.8]  # reads above -2 N
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in noisy)
    fired = [mon.check(lambda ref: -0.5, 0.0) for _ in range(6)]
    # the third unloaded cycle: (-3.5 - 3.2 - 2.8 - 3 * 0.5) / 6 = -1.83 N, the first above -2 N
    assert fired[:2] == [None, None] and fired[2] is g


def test_a_mean_restarts_with_the_monitor() -> None:
    g = Guard("mean", FZ, ">", -1.0, window=0.06, label="in_hole")  # 3 cycles
    mon = GuardMonitor((g,), 0.02)
    assert [mon.check(lambda ref: 0.0, 0.0) for _ in range(3)] == [None, None, g]
    mon.reset()
    assert [mon.check(lambda ref: 0.0, 0.0) for _ in range(3)] == [None, None, g]


def test_monitor_reset_clears_the_window() -> None:
    g = Guard("impulse", FZ, ">", 1.0, window=0.04)
    mon = GuardMonitor((g,), 0.02)
    for v in (0.0, 0.0):
        assert mon.check(lambda ref, v=v: v, 0.0) is None
    mon.reset()
    # after a reset the old low samples are gone: a high level alone is not a jump
    for _ in range(5):
        assert mon.check(lambda ref: 5.0, 0.0) is None


def test_monitor_threshold_and_timeout_order() -> None:
    contact = Guard("threshold", FZ, "<", -2.0, label="contact")
    timeout = Guard("timeout", None, ">=", 1.0, outcome="fail", label="timeout")
    mon = GuardMonitor((contact, timeout), 0.02)
    assert mon.check(lambda ref: -1.0, 0.5) is None
    assert mon.check(lambda ref: -1.0, 1.0) is timeout
    assert mon.check(lambda ref: -3.0, 0.5) is contact
    # both fire in one cycle: the failure wins, though listed after the success
    assert mon.check(lambda ref: -3.0, 1.0) is timeout
    # of two guards with the same outcome, the first listed wins
    deep = Guard("threshold", FZ, "<", -2.5, label="deep")
    mon = GuardMonitor((contact, deep, timeout), 0.02)
    assert mon.check(lambda ref: -3.0, 0.5) is contact
    too_deep = Guard("threshold", FZ, "<", -2.5, outcome="fail", label="too_deep")
    mon = GuardMonitor((contact, timeout, too_deep), 0.02)
    assert mon.check(lambda ref: -3.0, 1.0) is timeout


def test_stall_detector() -> None:
    cmd = [0.02] * 50
    assert stalled(cmd, [0.001] * 50, 0.25)
    assert not stalled(cmd, [0.019] * 50, 0.25)
    assert not stalled(cmd, [-0.019] * 50, 0.25)  # the wrist may count the other way round
    assert not stalled([0.0] * 50, [0.0] * 50, 0.25)  # nothing commanded: no jam


def test_an_and_guard_fires_only_in_a_cycle_where_every_part_holds() -> None:
    """`impulse force z > 1.5 N within 0.1 s and force z > -1.5 N`: a 2.5 N swing that stays
    loaded (-5 -> -2.5 N) is no notch; the drop that unloads the contact (-3 -> -0.5 N) is."""
    level = Guard("threshold", FZ, ">", -1.5)
    g = Guard("impulse", FZ, ">", 1.5, window=0.1, label="notch", also=(level,))
    assert g.parts() == (g, level)
    mon = GuardMonitor((g,), 0.02)
    swing = [-5.0] * 6 + [-4.0, -2.5, -3.0]
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in swing)
    mon.reset()
    drop = [-3.0] * 6 + [-2.0]  # the impulse is under way, the contact still loaded
    assert all(mon.check(lambda ref, v=v: v, 0.0) is None for v in drop)
    assert mon.check(lambda ref: -0.5, 0.0) is g  # both hold in this cycle
    # each part alone fires where the conjunction does not
    alone = GuardMonitor((Guard("impulse", FZ, ">", 1.5, window=0.1),), 0.02)
    assert [alone.check(lambda ref, v=v: v, 0.0) is not None for v in swing][-2] is True


def test_an_and_part_keeps_its_own_history_while_another_part_fails() -> None:
    """A sustained part counts its cycles even in cycles where the other part is false."""
    held = Guard("threshold", FZ, "<", -2.0, window=0.06)  # 4 samples in a row
    g = Guard("timeout", None, ">=", 1.0, also=(held,), label="pressed")
    mon = GuardMonitor((g,), 0.02)
    for t in (0.0, 0.02, 0.04):  # pressed for 3 cycles before the time-out part holds
        assert mon.check(lambda ref: -3.0, t) is None
    assert mon.check(lambda ref: -3.0, 1.0) is g  # the 4th pressed cycle, at 1 s
