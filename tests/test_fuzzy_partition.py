"""Partitions: knot layout, term counts, validation, partition of unity, continuity at knots."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from skilllang.fuzzy import Controller, Partition
from skilllang.fuzzy.bspline import basis_in_span
from skilllang.fuzzy.partition import MIN_RELATIVE_WIDTH


def random_partition(seed: int, order: int, n_inner: int) -> Partition:
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(-10.0, 10.0, n_inner))
    return Partition.from_knots(np.concatenate([[-10.0], inner, [10.0]]), order)


knot_lists = st.lists(st.floats(-9.5, 9.5, allow_nan=False), min_size=0, max_size=6,
                      unique=True).map(lambda v: [-10.0, *sorted(v), 10.0]).filter(
    lambda k: min(np.diff(k)) >= 20.0 * MIN_RELATIVE_WIDTH)  # narrower ones are refused


def well_spaced(knots: list[float]) -> bool:
    return bool(np.min(np.diff(knots)) > 1e-3)


def test_order_three_has_one_virtual_term_per_end():
    p = Partition.uniform(-10.0, 10.0, 5, order=3)
    assert (p.n_basis, p.n_virtual, p.n_core) == (7, 1, 5)
    assert p.core_range == range(1, 6)
    np.testing.assert_allclose(p.knots, [-18, -14, -10, -6, -2, 2, 6, 10, 14, 18])


@pytest.mark.parametrize(("order", "n_virtual", "n_basis"), [(2, 0, 5), (3, 1, 7), (4, 1, 7),
                                                              (5, 2, 9), (6, 2, 9)])
def test_uniform_gives_the_requested_core_terms(order, n_virtual, n_basis):
    p = Partition.uniform(0.0, 1.0, 5, order)
    assert p.n_core == 5
    assert p.n_virtual == n_virtual
    assert p.n_basis == n_basis == p.n_intervals + order - 1
    assert len(p.knots) == p.n_intervals + 1 + 2 * (order - 1)


def test_virtual_knots_mirror_the_end_spacing():
    p = Partition.from_knots([-10.0, -4.0, -1.0, 0.0, 2.0, 10.0], order=4)
    # left: spacings 6, 3, 1 mirrored outwards; right: 8, 2, 1
    np.testing.assert_allclose(p.knots[:3], [-20.0, -19.0, -16.0])
    np.testing.assert_allclose(p.knots[-3:], [18.0, 20.0, 21.0])


def test_few_intervals_repeat_the_innermost_spacing():
    p = Partition.from_knots([0.0, 1.0, 3.0], order=5)
    # left spacings out: 1, 2, then 2 repeats; right: 2, 1, then 1 repeats
    np.testing.assert_allclose(p.knots, [-7, -5, -3, -1, 0, 1, 3, 5, 6, 7, 8])


@pytest.mark.parametrize(("args", "message"), [
    ((0.0, 1.0, 5, 1), "order"),
    ((1.0, 1.0, 5, 3), "lo < hi"),
    ((2.0, 1.0, 5, 3), "lo < hi"),
    ((0.0, 1.0, 1, 3), "at least 2 terms"),
    ((0.0, 1.0, 1, 2), "at least 2 terms"),
    ((0.0, 1.0, 4.5, 3), "integer"),
])
def test_uniform_rejects_bad_arguments(args, message):
    with pytest.raises(ValueError, match=message):
        Partition.uniform(*args)


@pytest.mark.parametrize("knots", [[0.0, 0.0, 1.0], [0.0, 2.0, 1.0], [1.0], [0.0, float("nan")]])
def test_from_knots_rejects_bad_knots(knots):
    with pytest.raises(ValueError, match="knots"):
        Partition.from_knots(knots, 3)


@pytest.mark.parametrize("order", [2, 3, 6])
def test_knots_too_large_for_the_basis_arithmetic_are_refused(order):
    # found by the language's mutation test: `in [-1e308 mm, 5 mm]` overflowed in the kernel
    with pytest.raises(ValueError, match="within"):
        Partition.uniform(-1e305, 5e-3, 3, order)
    with pytest.raises(ValueError, match="within"):
        Partition.from_knots([0.0, 1.0, 2e30], order)
    wide = Partition.uniform(-1e30, 1e30, 7, order)  # at the bound, every basis stays finite
    c = Controller("c", [wide], np.ones(wide.n_basis))
    assert c.evaluate(np.array([1e29])) == pytest.approx(1.0)  # a partition of unity


def test_an_interval_too_narrow_to_divide_by_is_refused():
    Partition.from_knots([-10.0, 0.0, 1e-10, 10.0], 3)  # fine: 5e-12 of the universe
    for tiny in (1e-12, 5e-324):  # the latter's reciprocal overflows to inf
        with pytest.raises(ValueError, match="knot intervals must be at least"):
            Partition.from_knots([-10.0, 0.0, tiny, 10.0], 3)


@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_basis_equals_scipy_bspline(order):
    p = random_partition(order, order, 4)
    xs = np.linspace(p.lo, p.hi, 301)
    dense = p.basis_matrix(xs)
    for i in range(p.n_basis):
        ref = BSpline.basis_element(p.knots[i:i + order + 1], extrapolate=False)(xs)
        np.testing.assert_allclose(dense[:, i], np.nan_to_num(ref), atol=1e-13, rtol=0)


@settings(max_examples=40, deadline=None)
@given(knots=knot_lists, order=st.integers(2, 5), x=st.floats(-12.0, 12.0))
def test_partition_of_unity_and_local_support(knots, order, x):
    p = Partition.from_knots(knots, order)
    first, values = p.basis(x)
    assert values.shape == (order,)
    assert np.all(values >= -1e-15)
    assert values.sum() == pytest.approx(1.0, abs=1e-13)
    assert 0 <= first <= p.n_basis - order
    xc = min(max(x, p.lo), p.hi)
    for r in range(order):  # each active term's support contains x
        a, b = p.support(first + r)
        assert a <= xc <= b


def test_outside_the_universe_is_clipped():
    p = random_partition(7, 3, 3)
    for outside, edge in ((p.lo - 5.0, p.lo), (p.hi + 1e6, p.hi)):
        f_out, v_out = p.basis(outside)
        f_edge, v_edge = p.basis(edge)
        assert f_out == f_edge
        np.testing.assert_array_equal(v_out, v_edge)


def test_batch_basis_equals_scalar_basis():
    p = random_partition(3, 4, 5)
    xs = np.concatenate([np.linspace(p.lo - 1, p.hi + 1, 97), p.inner])
    first, values = p.basis_batch(xs)
    for x, f, v in zip(xs, first, values, strict=True):
        f1, v1 = p.basis(x)
        assert f == f1
        np.testing.assert_allclose(v, v1, atol=1e-14, rtol=0)


def test_nan_input_is_rejected():
    p = Partition.uniform(-1.0, 1.0, 3)
    with pytest.raises(ValueError, match="NaN"):
        p.basis(float("nan"))
    with pytest.raises(ValueError, match="NaN"):
        p.basis_batch(np.array([0.0, np.nan]))


def piece_derivatives(p: Partition, span: int, at: float, max_nu: int) -> np.ndarray:
    """Derivatives 0..max_nu at `at` of the polynomial pieces of all bases on one span.

    The piece is sampled at k points inside its own interval and fitted exactly (degree k-1),
    so the derivatives are those of the left or right piece, not a finite difference across.
    """
    k = p.order
    a, b = p.knots[span], p.knots[span + 1]
    xs = np.linspace(a, b, k + 2)
    samples = np.array([basis_in_span(p.knots.tolist(), span, x, k - 1) for x in xs])
    out = np.zeros((max_nu + 1, k))  # [derivative order, basis r of the span]
    for r in range(k):
        poly = np.polynomial.Polynomial.fit(xs, samples[:, r], k - 1, domain=[a, b], window=[a, b])
        for nu in range(max_nu + 1):
            out[nu, r] = poly.deriv(nu)(at)
    return out


@pytest.mark.parametrize("order", [2, 3, 4])
def test_continuity_of_order_k_minus_2_at_knots(order):
    p = random_partition(11, order, 4)
    k = order
    t = p.knots
    for span in range(k, p.n_intervals + k - 1):  # interior knots of the universe: t[span]
        knot = t[span]
        left = np.zeros((k, p.n_basis))
        right = np.zeros((k, p.n_basis))
        for side, s in ((left, span - 1), (right, span)):
            d = piece_derivatives(p, s, knot, k - 1)
            for r in range(k):
                side[:, s - k + 1 + r] = d[:, r]
        scale = np.max(np.abs(left), axis=1, keepdims=True) + 1.0
        # derivatives 0..k-2 agree from both sides ...
        np.testing.assert_allclose(left[: k - 1] / scale[: k - 1], right[: k - 1] / scale[: k - 1],
                                   atol=1e-8)
        # ... and the (k-1)-th jumps: the continuity order is exactly k-2
        assert np.max(np.abs(left[k - 1] - right[k - 1])) > 1e-3


def test_peak_of_a_uniform_core_term_is_its_centre():
    p = Partition.uniform(-10.0, 10.0, 5, order=3)
    assert p.peak(3) == pytest.approx(0.0, abs=0.11)


def test_partition_is_plain_comparable_data():
    a = Partition.uniform(-1.0, 1.0, 4, 3)
    b = Partition.from_dict(a.to_dict())
    assert a == b and hash(a) == hash(b)
    assert a != Partition.uniform(-1.0, 1.0, 4, 4)
    assert "inner=" in repr(a)
