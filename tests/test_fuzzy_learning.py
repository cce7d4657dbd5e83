"""Learning rules (a), (b), (c): exact updates, rate schedule, delay buffer, analytic plants.

The plants here are small analytic models (units mm and N, one call = one 20 ms cycle):

- `press`: the tool starts touching a surface and must press with F_d = -5 N. The contact is
  Hooke's law with a nonlinear stiffness the learner does not know, F = -(k1 d + k3 d^3) for
  depth d (bilateral, so a retreat reads as a pull). The controller's one input is the force
  error, its output a position correction per cycle; a correction shows in the force `delay`
  cycles later. A positive correction presses deeper and lowers F, so sign = +1.
- `chain`: the tool holds an object together with a second, yielding arm (a closed chain);
  its sensor has a constant offset, so nulling the measured force means pushing the partner
  away forever. Inputs: force error and drift (the accumulated correction).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import pytest

from skilllang.fuzzy import Controller, Learner, LearningRule, Partition, written_bounds

FORCE_KNOTS = (-10.0, -6.0, -3.0, -1.5, -0.5, 0.0, 0.5, 1.5, 3.0, 6.0, 10.0)  # finer near zero


@dataclass(frozen=True)
class PressPlant:
    k1: float = 10.0  # N/mm
    k3: float = 5.0  # N/mm^3
    desired: float = -5.0  # N
    delay: int = 1  # cycles between a correction and the force it causes
    cycles: int = 100

    def force(self, depth: float) -> float:
        return -(self.k1 * depth + self.k3 * depth**3)


def press_practice(plant: PressPlant, rule: LearningRule, steps: int,
                   learner_delay: int | None = None,
                   traces: list[np.ndarray] | None = None) -> tuple[list[float], Controller]:
    """RMS force error per practice step, from zero vertices (each step's errors appended to
    `traces` when given).

    The RMS is over cycles `delay`.. : the errors before that are measured before any
    correction could show, are the same 5 N in every step and no controller can change them
    (counted in, they would put a floor of 5 N * sqrt((delay - 1) / 99) under every RMS).
    """
    c = Controller.zeros("press", [Partition.from_knots(FORCE_KNOTS, 3)])
    learner = Learner(c, rule, delay=learner_delay or plant.delay)
    rms = []
    for step in range(steps):
        learner.begin_practice(step)
        position = 0.0
        visible = deque([position] * plant.delay, maxlen=plant.delay)  # not yet seen by the sensor
        errors = []
        for _ in range(plant.cycles):
            e = plant.force(visible[0]) - plant.desired
            y = c.evaluate([e])
            learner.update([e], e)
            position += y
            visible.append(position)
            errors.append(e)
            if abs(position) > 100.0:  # the arm would have hit its safety limit
                return [*rms, float("inf")], c
        if traces is not None:
            traces.append(np.array(errors))
        rms.append(float(np.sqrt(np.mean(np.square(errors[plant.delay:])))))
    return rms, c


# -- the rule objects -----------------------------------------------------------------------


def test_rate_schedule_halves_and_floors():
    rule = LearningRule("a", rate=0.01, rate_min=0.003, halve_every=2)
    assert [rule.rate_at(s) for s in range(7)] == pytest.approx(
        [0.01, 0.01, 0.005, 0.005, 0.003, 0.003, 0.003])
    assert LearningRule("a", rate=0.01).rate_at(50) == 0.01
    osc = LearningRule("c", rate=0.01, rate_osc=0.04, halve_every=1)
    assert osc.rate_osc_at(2) == pytest.approx(0.01)
    assert LearningRule("c", rate=0.02).rate_osc_at(0) == 0.04  # default eps_O = 2 eps


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"kind": "d"}, "kind"),
    ({"rate": -0.1}, "rate"),
    ({"rate": float("nan")}, "rate"),
    ({"rate_min": -1.0}, "minimum"),
    ({"halve_every": 0}, "halve_every"),
    ({"rate_osc": -1.0}, "oscillation"),
    ({"window": -1}, "window"),
    ({"gamma": -1.0}, "gamma"),
    ({"sign": 0.5}, "sign"),
])
def test_rule_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearningRule(**kwargs)
    with pytest.raises(ValueError, match="practice step"):
        LearningRule().rate_at(-1)


def test_learner_rejects_zero_delay():
    c = Controller.zeros("c", [Partition.uniform(-1.0, 1.0, 3)])
    with pytest.raises(ValueError, match="delay"):
        Learner(c, LearningRule(), delay=0)


# -- exact updates --------------------------------------------------------------------------


def two_input_controller() -> Controller:
    return Controller.zeros("c", [Partition.uniform(-10.0, 10.0, 5, 3),
                                  Partition.from_knots([-1.0, -0.2, 0.0, 0.5, 1.0], 4)])


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_update_moves_the_vertices_fired_delay_cycles_ago(delay):
    c = two_input_controller()
    rule = LearningRule("a", rate=0.02, sign=-1.0)
    learner = Learner(c, rule, delay=delay)
    rng = np.random.default_rng(delay)
    xs = [rng.uniform([-12.0, -1.2], [12.0, 1.2]).tolist() for _ in range(delay + 4)]
    errors = rng.normal(size=len(xs)).tolist()
    expected = np.zeros(c.vertices.size)
    for t, (x, e) in enumerate(zip(xs, errors, strict=True)):
        applied = learner.update(x, e)
        if t < delay:
            assert applied == 0.0
        else:
            f = c.firing(xs[t - delay])
            expected[f.index] += -1.0 * 0.02 * e * f.weight
            assert applied == pytest.approx(-0.02 * e)
        np.testing.assert_allclose(c.flat_vertices, expected, atol=1e-15)
    assert len(learner.pending()) == delay
    np.testing.assert_array_equal(learner.pending()[-1].index, c.firing(xs[-1]).index)


def test_passing_the_firing_gives_the_same_update():
    a, b = two_input_controller(), two_input_controller()
    la, lb = Learner(a, LearningRule("a", 0.1)), Learner(b, LearningRule("a", 0.1))
    for x, e in (([1.0, 0.3], 2.0), ([-3.0, -0.1], -1.0), ([7.0, 0.9], 0.5)):
        la.update(x, e)
        lb.update(x, e, firing=b.firing(x))
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-15, rtol=0)  # same up to rounding
    assert np.abs(a.vertices).max() > 0.0


def test_begin_practice_sets_the_rate_and_empties_the_buffer():
    c = two_input_controller()
    learner = Learner(c, LearningRule("a", rate=0.04, halve_every=1))
    learner.update([1.0, 0.0], 1.0)
    learner.begin_practice(2)
    assert learner.rate == pytest.approx(0.01)
    assert learner.update([2.0, 0.1], 3.0) == 0.0  # nothing buffered from the old step
    assert np.all(c.vertices == 0.0)
    assert learner.update([2.0, 0.1], 3.0) == pytest.approx(0.03)


def test_rule_b_adds_the_cubic_pull_back():
    c = two_input_controller()
    learner = Learner(c, LearningRule("b", rate=0.01, gamma=0.5))
    learner.update([0.0, 0.4], 0.0, drift=0.4)
    step = learner.update([1.0, 0.6], 2.0, drift=0.6)
    assert step == pytest.approx(0.01 * 2.0 - 0.01 * 0.5 * 0.6**3)
    # the pull-back has the drift's opposite sign whatever the error's sign convention
    neg = Learner(two_input_controller(), LearningRule("b", rate=0.01, gamma=0.5, sign=-1.0))
    neg.update([0.0, 0.0], 0.0)
    assert neg.update([0.0, 0.0], 0.0, drift=2.0) == pytest.approx(-0.01 * 0.5 * 8.0)


def test_rule_c_takes_back_the_last_updates_on_a_sign_change():
    """e(t) e(t-1) < 0: no update for e(t); the last T updates are taken back at eps_O, each
    at its own firing; with the same sign, rule (a)."""
    c = Controller.zeros("c", [Partition.uniform(-10.0, 10.0, 5, 3)])
    learner = Learner(c, LearningRule("c", rate=0.01, rate_osc=0.05, window=2))
    xs, es = (-7.0, -2.0, 1.0, 4.0, 6.0, 9.0), (1.0, 2.0, 3.0, -1.0, -2.0, 4.0)
    expected = np.zeros(c.vertices.size)

    def add(x: float, step: float) -> None:
        f = c.firing([x])
        expected[f.index] += step * f.weight

    for t, (x, e) in enumerate(zip(xs, es, strict=True)):
        applied = learner.update([x], e)
        if t in (1, 2, 4):  # same sign as e(t-1): rule (a) on x(t-1)'s firing
            add(xs[t - 1], 0.01 * e)
            assert applied == pytest.approx(0.01 * e)
        elif t in (3, 5):  # sign change: take back the updates of cycles t-1 and t-2
            add(xs[t - 2], -0.05 * es[t - 1])
            add(xs[t - 3], -0.05 * es[t - 2])
            assert applied == 0.0
        else:
            assert applied == 0.0  # t = 0: the buffer is filling
        np.testing.assert_allclose(c.flat_vertices, expected, atol=1e-15)
    assert learner.oscillations == 2


@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize("window", [0, 1, 2, 4])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rule_c_matches_its_formula_for_any_delay_window_and_sign(delay, window, sign):
    """Against the formula written out cycle by cycle: with the same sign as e(t-1), eps *
    e(t) on x(t - delay)'s firing; on a sign change, -eps_O * e(t - tau) on x(t - tau -
    delay)'s firing for tau = 1..T, as far back as the practice step goes (two steps here,
    random inputs and errors, one error exactly zero)."""
    rng = np.random.default_rng(100 * delay + 10 * window + int(sign > 0))
    c = two_input_controller()
    learner = Learner(c, LearningRule("c", rate=0.01, rate_osc=0.03, window=window, sign=sign),
                      delay=delay)
    expected = np.zeros(c.vertices.size)

    def add(x: list[float], step: float) -> None:
        f = c.firing(x)
        expected[f.index] += step * f.weight

    for step in range(2):
        learner.begin_practice(step)
        xs = [rng.uniform([-11.0, -1.1], [11.0, 1.1]).tolist() for _ in range(30)]
        es = rng.normal(size=30) + 0.3 * rng.choice([-1.0, 1.0])
        es[rng.integers(30)] = 0.0
        for t in range(30):
            learner.update(xs[t], float(es[t]))
            if t >= delay:
                if es[t] * es[t - 1] < 0.0:
                    for tau in range(1, window + 1):
                        if t - tau - delay < 0:
                            break
                        add(xs[t - tau - delay], -sign * 0.03 * es[t - tau])
                else:
                    add(xs[t - delay], sign * 0.01 * es[t])
            np.testing.assert_allclose(c.flat_vertices, expected, rtol=0, atol=1e-14)


def test_rule_c_takes_back_only_what_the_practice_step_has_seen():
    c = Controller.zeros("s", [Partition.uniform(-10.0, 10.0, 5, 3)])
    learner = Learner(c, LearningRule("c", rate=0.01, rate_osc=0.05, window=5))
    f = c.firing([0.5])
    fired = np.zeros(c.vertices.size)
    fired[f.index] = f.weight
    for e in (1.0, 2.0, -1.0):  # one update (0.01 * 2.0), then a sign change takes it back
        learner.update([0.5], e)
    np.testing.assert_allclose(c.flat_vertices, (0.01 * 2.0 - 0.05 * 2.0) * fired, atol=1e-15)
    learner.begin_practice(1)  # a new practice step: nothing to take back
    before = c.flat_vertices.copy()
    for e in (1.0, -1.0):
        learner.update([0.5], e)
    np.testing.assert_array_equal(c.flat_vertices, before)


# -- the analytic plants --------------------------------------------------------------------


def test_rule_a_learns_to_press_from_zero_vertices():
    rms, c = press_practice(PressPlant(), LearningRule("a", rate=0.05), steps=5)
    assert rms[4] <= 0.1 * rms[0], rms
    assert all(b < a for a, b in zip(rms, rms[1:], strict=False)), rms
    # the learned controller presses harder for a larger positive error (more force to make)
    ys = [c.evaluate([e]) for e in (0.5, 1.5, 3.0, 5.0)]
    assert ys == sorted(ys) and ys[0] > 0.0


def test_the_sign_convention_matters():
    """The same rule with the wrong sign makes the error grow on a plant of known sign."""
    good, _ = press_practice(PressPlant(), LearningRule("a", rate=0.05, sign=+1.0), steps=3)
    bad, _ = press_practice(PressPlant(), LearningRule("a", rate=0.05, sign=-1.0), steps=3)
    assert bad[-1] > 10.0 * good[-1]


def test_rule_c_learns_like_rule_a_without_extra_delay():
    """With the one cycle of delay the learner credits, (c) learns as (a) does at the same
    rate: the take-backs of its sign changes cost at most a few per cent in any step."""
    plant = PressPlant()
    plain, _ = press_practice(plant, LearningRule("a", rate=0.03), steps=8)
    taken, _ = press_practice(plant, LearningRule("c", rate=0.03, rate_osc=0.06, window=2),
                              steps=8)
    assert taken[-1] < 0.1 * taken[0], taken
    assert taken == pytest.approx(plain, rel=0.1), (plain, taken)


def sign_changes(errors: np.ndarray) -> int:
    return int(np.sum(errors[1:] * errors[:-1] < 0.0))


def test_rule_c_converges_with_two_cycles_of_delay_where_a_oscillates():
    """The plant answers two cycles late; the learner credits the previous cycle's firing, as
    the runtime and the paper's rule do. Plain (a) at the paper's eps = 0.01 mm/N learns for a
    step, then oscillates with a growing amplitude and diverges; (c), taking back the last two
    updates at eps_O = 2 eps on every sign change, settles and stays settled."""
    plant = PressPlant(delay=2)
    plain_traces: list[np.ndarray] = []
    plain, _ = press_practice(plant, LearningRule("a", rate=0.01), 50, learner_delay=1,
                              traces=plain_traces)
    # (a): an oscillation about the set-point whose amplitude grows from step to step ...
    tails = [t[50:] for t in plain_traces]
    assert all(sign_changes(t) >= 10 for t in tails[2:]), [sign_changes(t) for t in tails]
    amplitude = [float(np.abs(t).max()) for t in tails]
    assert amplitude[4] > 10.0 * amplitude[1], amplitude
    assert plain[-1] == float("inf") and len(plain) < 10, plain  # ... until it diverges
    damped_traces: list[np.ndarray] = []
    damped, _ = press_practice(plant, LearningRule("c", rate=0.01, rate_osc=0.02, window=2),
                               50, learner_delay=1, traces=damped_traces)
    assert len(damped) == 50 and max(damped[15:]) < 0.4 and damped[-1] < 0.35, damped
    assert float(np.abs(damped_traces[-1][60:]).max()) < 0.01  # the error dies out in a step


def chain_practice(rule: LearningRule, cycles: int, offset: float = 1.0) -> float:
    """Largest |drift| (mm) in one practice step of the offset-sensor closed chain."""
    c = Controller.zeros("chain", [Partition.uniform(-10.0, 10.0, 7, 3),
                                   Partition.uniform(-20.0, 20.0, 7, 3)])
    learner = Learner(c, rule)
    learner.begin_practice(0)
    own, partner, worst = 0.0, 0.0, 0.0
    for _ in range(cycles):
        error = -2.0 * (own - partner) + offset  # measured internal force - desired 0 N
        x = [error, own]
        y = c.evaluate(x)
        learner.update(x, error, drift=own)
        partner += 0.3 * (own - partner)  # the partner arm yields to the internal force
        own += y
        worst = max(worst, abs(own))
    return worst


def test_rule_b_keeps_the_drift_bounded_with_a_sensor_offset():
    gamma, offset = 0.01, 1.0
    # (a) nulls the biased reading by pushing the partner away: the drift grows with time
    a_short = chain_practice(LearningRule("a", rate=0.05), 300, offset)
    a_long = chain_practice(LearningRule("a", rate=0.05), 600, offset)
    assert a_long > 1.8 * a_short > 30.0
    # (b) settles where the cubic pull-back balances the offset: e = gamma * z^3
    b_short = chain_practice(LearningRule("b", rate=0.05, gamma=gamma), 300, offset)
    b_long = chain_practice(LearningRule("b", rate=0.05, gamma=gamma), 600, offset)
    bound = (offset / gamma) ** (1.0 / 3.0)
    assert b_long == pytest.approx(b_short, rel=0.02)
    assert b_long < 1.2 * bound


# -- an oscillation the loop did not make ---------------------------------------------------

ZCTL_KNOTS = (-10.0, -4.0, -1.5, -0.5, 0.5, 1.5, 4.0, 10.0)  # screw.skill's FzErr


def slope_learned_from_vibration(rule: LearningRule, hz: float, cycles: int = 2000) -> float:
    """Mean slope (mm/N) between -1 and +1 N that `rule` learns, from zero vertices, when the
    error is a +-2 N vibration at `hz` (50 Hz control) that no correction changes: a hand
    whose joints shake, the contact bouncing whatever the map does."""
    c = Controller.zeros("z", [Partition.from_knots(ZCTL_KNOTS, 3)])
    learner = Learner(c, rule)
    for t in range(cycles):
        e = 2.0 * float(np.sin(2.0 * np.pi * hz * t / 50.0 + 0.3))
        c.evaluate([e])
        learner.update([e], e)
    return (c.evaluate([1.0]) - c.evaluate([-1.0])) / 2.0


def test_oscillation_rate_keeps_its_ratio_to_eps_on_the_floor():
    """eps_O follows eps down the schedule and onto its floor: on rate_min itself the two were
    equal from the step eps reached it (screw.skill's ZCtl from step 6), and eps_O > eps is
    what keeps rule (c) stable."""
    zctl = LearningRule("c", rate=0.01, rate_osc=0.02, halve_every=1, rate_min=0.0002)
    assert [zctl.rate_osc_at(s) / zctl.rate_at(s) for s in range(60)] == pytest.approx([2.0] * 60)
    assert zctl.rate_osc_at(6) == pytest.approx(0.0004)  # eps 0.01 / 64 < 0.0002: the floor
    assert zctl.rate_osc_at(5) == pytest.approx(0.02 / 32)  # above the floor as before
    default = LearningRule("c", rate=0.02, halve_every=2, rate_min=0.005)  # eps_O = 2 eps
    assert default.rate_osc_at(10) == pytest.approx(0.01)


@pytest.mark.parametrize("floor", [0.005, 0.002])
def test_rule_c_stays_stable_on_the_rate_floor_over_a_long_practice(floor):
    """Two cycles of delay, halving every step down to a floor: with eps_O = eps on the floor
    (as before 2026-12-18) the loop's oscillation grew back after it (min 0.005: diverged at
    step 34; min 0.002: 11 N RMS at step 100); keeping eps_O = 2 eps it settles."""
    rule = LearningRule("c", rate=0.01, rate_osc=0.02, window=2, halve_every=1, rate_min=floor)
    rms, _ = press_practice(PressPlant(delay=2), rule, 100, learner_delay=1)
    assert len(rms) == 100 and max(rms[5:]) < 0.4, rms


def test_rule_c_learns_a_slope_of_the_wrong_sign_from_a_fast_outside_vibration():
    """Rule (c) reads every sign change of the error as an oscillation its own updates made.
    A vibration of 8 Hz changes the sign every 3.1 cycles, so each half-wave has about two
    plain steps and the sign change at its end takes both back at 2 eps: what the half-wave
    taught is removed twice over, and the map's slope near zero goes negative (the hand draws
    back from an underloaded contact; docs/fuzzy.md, "Rule (c) under an outside vibration").
    (a) learns the right sign from the same errors, and so does (c) at 2 Hz, where the
    half-waves are long. At a constant rate none of the (T, eps_O) measured that damp the
    two-delay plant keeps the sign at 8 Hz: T = 1 diverges there, and so does eps_O = eps with
    T = 2 (docs/fuzzy.md)."""
    shipped = LearningRule("c", rate=0.01, rate_osc=0.02, window=2)  # screw.skill's ZCtl
    assert slope_learned_from_vibration(LearningRule("a", rate=0.01), 8.0) == pytest.approx(
        3.442, abs=1e-3)
    assert slope_learned_from_vibration(shipped, 8.0) == pytest.approx(-4.570, abs=1e-3)
    assert slope_learned_from_vibration(shipped, 2.0) == pytest.approx(5.185, abs=1e-3)
    one_back = LearningRule("c", rate=0.01, rate_osc=0.02, window=1)
    assert slope_learned_from_vibration(one_back, 8.0) == pytest.approx(2.101, abs=1e-3)
    rms, _ = press_practice(PressPlant(delay=2), one_back, 50, learner_delay=1)
    assert rms[-1] == float("inf") and len(rms) < 10, rms  # ... but T = 1 does not damp


def test_rule_c_taking_back_once_learns_nothing_from_the_vibration_and_still_damps():
    """eps_O = eps (tried for screw.skill's ZCtl, not kept: docs/fuzzy.md): a short half-wave's
    plain steps come off exactly once, so the 8 Hz vibration leaves the map almost flat while
    a slow one still teaches the right sign. On the two-delay plant it diverges at a constant
    rate, but with the skill's schedule (halving every step, never below eps / 50) it settles
    as 2 eps does."""
    once = LearningRule("c", rate=0.01, rate_osc=0.01, window=2)
    assert slope_learned_from_vibration(once, 8.0) == pytest.approx(0.063, abs=1e-3)
    assert slope_learned_from_vibration(once, 2.0) == pytest.approx(5.716, abs=1e-3)
    constant, _ = press_practice(PressPlant(delay=2), once, 50, learner_delay=1)
    assert constant[-1] == float("inf") and len(constant) < 25, constant
    for osc in (0.01, 0.02):
        scheduled = LearningRule("c", rate=0.01, rate_osc=osc, window=2, halve_every=1,
                                 rate_min=0.0002)
        rms, _ = press_practice(PressPlant(delay=2), scheduled, 50, learner_delay=1)
        assert len(rms) == 50 and max(rms[1:]) < 0.4, (osc, rms)


# -- bounded learning -----------------------------------------------------------------------

ZCTL_WRITTEN = (-0.2, -0.2, -0.1, -0.02, 0.0, 0.02, 0.1, 0.2, 0.2)  # mm, virtual terms copied


def written_zctl() -> Controller:
    return Controller("z", [Partition.from_knots(ZCTL_KNOTS, 3)], np.array(ZCTL_WRITTEN))


def test_written_bounds_keep_the_magnitude_and_each_written_sign():
    lo, hi = written_bounds(np.array(ZCTL_WRITTEN), 0.5)
    assert lo.tolist() == [-0.5, -0.5, -0.5, -0.5, -0.5, 0.0, 0.0, 0.0, 0.0]
    assert hi.tolist() == [0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5, 0.5]
    lo, hi = written_bounds(np.array([[0.0, -0.3], [0.1, 0.2]]), 1.0)
    assert lo.tolist() == [-1.0, -1.0, 0.0, 0.0] and hi.tolist() == [1.0, 0.0, 1.0, 1.0]


def test_the_bound_must_be_positive():
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="learning bound must be finite and > 0"):
            LearningRule("a", bound=bad)


def vibration_map(rule: LearningRule, hz: float, cycles: int = 2000) -> Controller:
    """ZCtl's written map after learning from a +-2 N vibration no correction changes."""
    c = written_zctl()
    learner = Learner(c, rule)
    for t in range(cycles):
        e = 2.0 * float(np.sin(2.0 * np.pi * hz * t / 50.0 + 0.3))
        c.evaluate([e])
        learner.update([e], e)
    return c


def test_a_bounded_rule_c_keeps_the_slope_of_the_written_map_under_a_fast_vibration():
    """Unbounded, rule (c) turns the written map's slope near zero the wrong way under an 8 Hz
    vibration (docs/fuzzy.md); bounded, the vertices written either side of zero cannot cross
    it, so the map between -1 and +1 N keeps rising, and no vertex leaves the bound."""
    shipped = dict(kind="c", rate=0.01, rate_osc=0.02, window=2)
    free = vibration_map(LearningRule(**shipped), 8.0)
    assert free.evaluate([1.0]) - free.evaluate([-1.0]) < -1.0  # mm: the wrong sign
    bounded = vibration_map(LearningRule(**shipped, bound=0.5), 8.0)
    v = bounded.vertices
    assert v.min() >= -0.5 and v.max() <= 0.5
    assert np.all(v[:4] <= 0.0) and np.all(v[5:] >= 0.0)
    assert bounded.evaluate([1.0]) - bounded.evaluate([-1.0]) >= 0.0


def test_a_bounded_rule_does_not_steepen_past_its_bound():
    """A slow vibration teaches (a) and (c) a steep map (the lag-one correlation of an error
    the loop did not make); bounded, the largest correction stays the bound."""
    for kind in ("a", "c"):
        free = vibration_map(LearningRule(kind, rate=0.01), 2.0)
        assert np.abs(free.vertices).max() > 1.0, kind
        bounded = vibration_map(LearningRule(kind, rate=0.01, bound=0.5), 2.0)
        assert 0.45 < np.abs(bounded.vertices).max() <= 0.5, kind
        assert bounded.evaluate([2.0]) > bounded.evaluate([0.0]) > bounded.evaluate([-2.0])


def test_the_bound_is_the_written_map_also_from_other_starting_vertices():
    """Going on from saved vertices, the signs are still the written map's (`written=`)."""
    c = written_zctl()
    c.vertices = np.full(9, 0.7)  # saved vertices outside the bounds
    learner = Learner(c, LearningRule("a", rate=0.01, bound=0.5), written=np.array(ZCTL_WRITTEN))
    c.evaluate([1.0])
    learner.update([1.0], 1.0)
    learner.update([1.0], 1.0)  # the first move clips every vertex into its bounds
    assert c.vertices.tolist() == [0.0] * 4 + [0.5] * 5
    with pytest.raises(ValueError, match="written vertices of shape"):
        Learner(c, LearningRule("a", bound=0.5), written=np.zeros(3))


def test_a_bounded_rule_c_still_damps_the_two_delay_plant():
    """The bound leaves rule (c)'s damping of a loop with more delay than the learner credits
    alone: from the written map, on the two-delay plant (the paper's case), bounded it settles
    too, a little higher (0.48 against 0.37 N at step 50: unbounded, the vertex at +4 N goes
    to 0.42 mm, over the written 0.2 mm)."""
    plant = PressPlant(delay=2)
    out = {}
    for bound in (False, True):
        c = written_zctl()
        learner = Learner(c, LearningRule("c", rate=0.01, rate_osc=0.02, window=2,
                                          bound=0.2 if bound else None), delay=1)
        rms = []
        for step in range(50):
            learner.begin_practice(step)
            position, visible, errors = 0.0, deque([0.0] * 2, maxlen=2), []
            for _ in range(plant.cycles):
                e = plant.force(visible[0]) - plant.desired
                position += c.evaluate([e])
                learner.update([e], e)
                visible.append(position)
                errors.append(e)
            rms.append(float(np.sqrt(np.mean(np.square(errors[2:])))))
        out[bound] = rms
    assert max(out[True][1:]) < 0.5 and max(out[False][1:]) < 0.5, out
    assert out[False][-1] < out[True][-1] < out[False][-1] + 0.15, out


# -- leakage towards the written map and a dead zone -----------------------------------------


def three_vertex_controller() -> Controller:
    return Controller("c", [Partition.uniform(-1.0, 1.0, 3, 2)], np.array([0.1, -0.2, 0.3]))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"leak": 0.0}, "leak"), ({"leak": 1.0}, "leak"), ({"leak": float("nan")}, "leak"),
    ({"deadzone": 0.0}, "dead zone"), ({"deadzone": float("inf")}, "dead zone"),
])
def test_leak_and_dead_zone_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearningRule(**kwargs)


def test_leak_follows_the_rate_schedule():
    rule = LearningRule("a", rate=0.1, rate_min=0.04, halve_every=1, leak=0.2)
    assert [rule.leak_at(s) for s in range(4)] == pytest.approx([0.2, 0.1, 0.08, 0.08])
    assert LearningRule("a", rate=0.1).leak_at(3) == 0.0


@pytest.mark.parametrize("pass_firing", [False, True])
def test_leak_pulls_the_fired_vertices_towards_the_written_map_after_the_step(pass_firing):
    """x(t-1) = 0.25 fires vertices 1, 2 at 0.75, 0.25: the plain step 0.1 * 2 N moves them to
    -0.05 / 0.35 mm, then the leak takes 0.2 * N_i of each one's distance to its written
    value: -0.05 - 0.2 * 0.75 * 0.15 = -0.0725, 0.35 - 0.2 * 0.25 * 0.05 = 0.3475. The next
    cycle, with no error, only leaks, at x = -0.5 (vertices 0, 1 at 0.5 each). The same with
    the caller's Firing buffered instead of the Active block."""
    c = three_vertex_controller()
    learner = Learner(c, LearningRule("a", rate=0.1, leak=0.2))

    def update(x: float, e: float) -> float:
        return learner.update([x], e, firing=c.firing([x]) if pass_firing else None)

    update(0.25, 1.0)  # fills the buffer
    assert update(-0.5, 2.0) == pytest.approx(0.2)
    np.testing.assert_allclose(c.vertices, [0.1, -0.0725, 0.3475], atol=1e-15)
    update(0.0, 0.0)
    np.testing.assert_allclose(c.vertices, [0.1, -0.0725 - 0.1 * 0.1275, 0.3475], atol=1e-15)
    # from saved vertices the pull is to the written ones, not to where the run began
    c.vertices = np.zeros(3)
    learner = Learner(c, LearningRule("a", rate=0.1, leak=0.5), written=np.array([0.2, 0.2, 0.2]))
    learner.update([1.0], 0.0)
    learner.update([1.0], 0.0)
    np.testing.assert_allclose(c.vertices, [0.0, 0.0, 0.1], atol=1e-15)


def test_dead_zone_teaches_nothing_under_it_and_take_back_uses_what_was_taught():
    """Rule (c), E = 0.5 N: the 0.3 N cycle moves nothing; the 0.8 N one steps 0.08 at x =
    -0.5; the sign change at -1 N (raw errors) takes back the 0.8 N step at 2 eps and not the
    0.3 N one, which taught nothing."""
    c = three_vertex_controller()
    learner = Learner(c, LearningRule("c", rate=0.1, rate_osc=0.2, window=2, deadzone=0.5))
    learner.update([0.25], 1.0)
    assert learner.update([-0.5], 0.3) == 0.0
    np.testing.assert_allclose(c.vertices, [0.1, -0.2, 0.3], atol=1e-15)
    assert learner.update([0.0], 0.8) == pytest.approx(0.08)
    np.testing.assert_allclose(c.vertices, [0.14, -0.16, 0.3], atol=1e-15)
    learner.update([0.5], -1.0)
    assert learner.oscillations == 1
    np.testing.assert_allclose(c.vertices, [0.06, -0.24, 0.3], atol=1e-15)
    # a sign change from a cycle inside the dead zone is still a sign change
    learner.update([0.5], 0.2)
    assert learner.oscillations == 2


def vibration_drift(rule: LearningRule, hz: float, cycles: int) -> float:
    """Largest |d_i - w_i| (mm) of ZCtl's written map after `cycles` of a +-2 N vibration no
    correction changes (`vibration_map`)."""
    return float(np.abs(vibration_map(rule, hz, cycles).vertices - np.array(ZCTL_WRITTEN)).max())


def test_leak_bounds_the_drift_of_an_error_no_map_removes():
    """Open loop, the drift of (a) and (c) grows with the time learned (4 times the cycles,
    4 times the drift); with leak 0.02 it settles where drive and leak balance, within 1 mm,
    and four times longer moves it by less than 0.01 mm."""
    for kind in ("a", "c"):
        for hz in (2.0, 8.0):
            free = [vibration_drift(LearningRule(kind, rate=0.01), hz, n) for n in (2000, 8000)]
            assert free[1] > 3.5 * free[0] > 10.0, (kind, hz, free)
            held = [vibration_drift(LearningRule(kind, rate=0.01, leak=0.02), hz, n)
                    for n in (2000, 8000)]
            assert held[1] < 1.0 and abs(held[1] - held[0]) < 0.01, (kind, hz, held)


def disturbed_press(rule: LearningRule, steps: int, amplitude: float = 2.0, hz: float = 8.0
                    ) -> tuple[list[float], float]:
    """The press plant (one cycle of delay, 300 cycles a step) from ZCtl's written map, with
    an 8 Hz +-`amplitude` N force on the contact that no correction removes (a vibration):
    RMS per step and the largest |d_i - w_i| at the end (inf RMS: the arm ran off)."""
    plant = PressPlant(cycles=300)
    c = written_zctl()
    learner = Learner(c, rule)
    rms, t = [], 0
    for step in range(steps):
        learner.begin_practice(step)
        position, visible, errors = 0.0, 0.0, []
        for _ in range(plant.cycles):
            e = (plant.force(visible) - plant.desired
                 + amplitude * float(np.sin(2.0 * np.pi * hz * t / 50.0 + 0.3)))
            t += 1
            position += c.evaluate([e])
            learner.update([e], e)
            visible = position
            errors.append(e)
            if abs(position) > 100.0:
                return [*rms, float("inf")], float("inf")
        rms.append(float(np.sqrt(np.mean(np.square(errors[1:])))))
    return rms, float(np.abs(c.vertices - np.array(ZCTL_WRITTEN)).max())


def test_leak_keeps_rule_c_stable_under_an_unremovable_vibration_where_it_diverges():
    """Closed loop with the vibration, at a constant rate (a long `--practice` at the rate's
    floor): rule (c) turns its map near zero the wrong way and steepens it until the arm runs
    off (step 6); with leak 0.02 every step's RMS stays near the vibration's own (2.2 N) and
    no vertex ends more than 0.25 mm from its written value after 20 steps. A dead zone of
    1 N does not stop the divergence: the vibration's errors are larger than any dead zone
    that would leave the loop its learning (docs/fuzzy.md, "Leakage and a dead zone")."""
    shipped = dict(kind="c", rate=0.01, rate_osc=0.02, window=2)
    free, _ = disturbed_press(LearningRule(**shipped), 20)
    assert free[-1] == float("inf") and len(free) < 10, free
    held, drift = disturbed_press(LearningRule(**shipped, leak=0.02), 20)
    assert len(held) == 20 and max(held) < 2.5 and drift < 0.25, (held, drift)
    zoned, _ = disturbed_press(LearningRule(**shipped, deadzone=1.0), 20)
    assert zoned[-1] == float("inf"), zoned


def test_leak_leaves_the_clean_plant_most_of_its_learning():
    """Without the vibration, from the written map, 10 steps: leak 0.02 keeps over 90 % of
    the RMS the plain rule learns away, at a constant rate and with the skills' schedule
    (halving every step to eps / 50)."""
    for schedule in ({}, {"halve_every": 1, "rate_min": 0.0002}):
        rule = dict(kind="c", rate=0.01, rate_osc=0.02, window=2, **schedule)
        free, _ = disturbed_press(LearningRule(**rule), 10, amplitude=0.0)
        held, _ = disturbed_press(LearningRule(**rule, leak=0.02), 10, amplitude=0.0)
        assert held[0] == pytest.approx(free[0], abs=1e-3)  # the first step: written map
        assert (held[0] - held[-1]) > 0.9 * (free[0] - free[-1]) > 0.05, (schedule, free, held)


def test_dead_zone_learns_nothing_from_errors_under_it():
    """A +-0.4 N vibration under E = 0.5 N leaves the written map as it is (without the dead
    zone (a) steepens it); on the clean plant E = 1 N still learns (press from -5 N)."""
    kept = vibration_map(LearningRule("a", rate=0.01, deadzone=0.5), 8.0)
    c = written_zctl()
    learner = Learner(c, LearningRule("a", rate=0.01))
    for t in range(2000):
        e = 0.4 * float(np.sin(2.0 * np.pi * 8.0 * t / 50.0 + 0.3))
        c.evaluate([e])
        learner.update([e], e)
    assert np.abs(c.vertices - np.array(ZCTL_WRITTEN)).max() > 0.05
    c = written_zctl()
    learner = Learner(c, LearningRule("a", rate=0.01, deadzone=0.5))
    for t in range(2000):
        e = 0.4 * float(np.sin(2.0 * np.pi * 8.0 * t / 50.0 + 0.3))
        c.evaluate([e])
        learner.update([e], e)
    assert c.vertices.tolist() == list(ZCTL_WRITTEN)
    assert kept.vertices.shape == c.vertices.shape
    rms, _ = disturbed_press(LearningRule("a", rate=0.01, deadzone=1.0), 10, amplitude=0.0)
    assert rms[-1] < 0.8 * rms[0], rms


def test_a_leak_per_error_scales_with_the_error_and_is_nothing_without_one():
    """`leak_per` E (e-modification): the fraction is min(sigma_t * |e(t)| / E, 1). At 2 N
    with E = 2 N it is the constant leak's (the same numbers as above); at no error the map
    keeps what it learned, where the constant leak goes on pulling it back."""
    c = three_vertex_controller()
    learner = Learner(c, LearningRule("a", rate=0.1, leak=0.2, leak_per=2.0))
    learner.update([0.25], 1.0)
    learner.update([-0.5], 2.0)
    np.testing.assert_allclose(c.vertices, [0.1, -0.0725, 0.3475], atol=1e-15)
    learner.update([0.0], 0.0)
    np.testing.assert_allclose(c.vertices, [0.1, -0.0725, 0.3475], atol=1e-15)
    learner.update([0.0], -1.0)  # 1 N: half the fraction, at x = 0 (vertex 1 alone)
    np.testing.assert_allclose(c.vertices, [0.1, -0.1725 - 0.1 * (-0.1725 + 0.2), 0.3475],
                               atol=1e-15)
    for bad in ({"leak": 0.1, "leak_per": 0.0}, {"leak_per": 1.0}):
        with pytest.raises(ValueError, match="leak"):
            LearningRule("a", **bad)


def test_a_leak_per_error_holds_the_vibrated_plant_and_costs_the_clean_one_less():
    """On the vibrated press at a constant rate, leak 0.05 per 2 N holds as the constant
    leak 0.05 does (no divergence, the vertices within 0.25 mm of the written map); on the
    clean plant with the skills' schedule it keeps more of the learning (its RMS after 10
    steps lower than the constant leak's: 0.186 against 0.192 N, unleaked 0.182)."""
    shipped = dict(kind="c", rate=0.01, rate_osc=0.02, window=2)
    held, drift = disturbed_press(LearningRule(**shipped, leak=0.05, leak_per=2.0), 20)
    assert len(held) == 20 and max(held) < 2.5 and drift < 0.25, (held, drift)
    scheduled = dict(shipped, halve_every=1, rate_min=0.0002)
    free, _ = disturbed_press(LearningRule(**scheduled), 10, amplitude=0.0)
    sigma, _ = disturbed_press(LearningRule(**scheduled, leak=0.05), 10, amplitude=0.0)
    emod, _ = disturbed_press(LearningRule(**scheduled, leak=0.05, leak_per=2.0), 10,
                              amplitude=0.0)
    assert free[-1] < emod[-1] < sigma[-1], (free[-1], emod[-1], sigma[-1])
