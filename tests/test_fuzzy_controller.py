"""Controllers: exact agreement with scipy's NdBSpline, firing, marginal rules, plain data."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import NdBSpline

from skilllang.fuzzy import Controller, Firing, Partition, expand_marginal, vertices_from_rules


def random_controller(seed: int, orders: tuple[int, ...]) -> Controller:
    """Non-uniform knots on a different universe per input, random vertices."""
    rng = np.random.default_rng(seed)
    parts = []
    for j, k in enumerate(orders):
        lo, hi = -10.0 * (j + 1), 5.0 * (j + 1)
        inner = np.sort(rng.uniform(lo, hi, int(rng.integers(1, 5))))
        parts.append(Partition.from_knots(np.concatenate([[lo], inner, [hi]]), k))
    shape = tuple(p.n_basis for p in parts)
    return Controller("c", parts, rng.normal(size=shape))


def reference(c: Controller) -> NdBSpline:
    degrees = tuple(p.order - 1 for p in c.partitions)
    return NdBSpline(tuple(p.knots for p in c.partitions), c.vertices, degrees)


def points(c: Controller, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([p.lo for p in c.partitions]) - margin
    hi = np.array([p.hi for p in c.partitions]) + margin
    pts = rng.uniform(lo, hi, (n, len(lo)))
    # every knot and both ends of the universe, in each coordinate
    for j, p in enumerate(c.partitions):
        extra = np.tile(pts[0], (len(p.inner), 1))
        extra[:, j] = p.inner
        pts = np.vstack([pts, extra])
    return pts


def clip(c: Controller, X: np.ndarray) -> np.ndarray:
    lo = np.array([p.lo for p in c.partitions])
    hi = np.array([p.hi for p in c.partitions])
    return np.clip(X, lo, hi)


ORDER_SETS = [orders for q in (1, 2, 3, 4) for orders in
              itertools.product((2, 3, 4), repeat=q) if q < 3 or len(set(orders)) == 1]
ORDER_SETS += [(2, 3, 4), (4, 2, 3, 3)]


@pytest.mark.parametrize("orders", ORDER_SETS, ids=lambda o: "k" + "".join(map(str, o)))
def test_evaluate_equals_ndbspline(orders):
    c = random_controller(sum(orders) * 7 + len(orders), orders)
    X = points(c, 200, seed=len(orders))
    ref = reference(c)(X)
    batch = c.evaluate_batch(X)
    np.testing.assert_allclose(batch, ref, atol=1e-12, rtol=0)
    single = np.array([c.evaluate(x) for x in X[:60]])
    np.testing.assert_allclose(single, ref[:60], atol=1e-12, rtol=0)
    single_list = np.array([c.evaluate(x.tolist()) for x in X[-20:]])
    np.testing.assert_allclose(single_list, ref[-20:], atol=1e-12, rtol=0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), orders=st.sampled_from(ORDER_SETS))
def test_evaluate_equals_ndbspline_random(seed, orders):
    c = random_controller(seed, orders)
    X = points(c, 20, seed=seed)
    np.testing.assert_allclose(c.evaluate_batch(X), reference(c)(X), atol=1e-12, rtol=0)
    x = X[3]
    assert c.evaluate(x) == pytest.approx(float(reference(c)(x)[()]), abs=1e-12)


def test_six_inputs_and_batch_larger_than_a_chunk():
    c = random_controller(5, (3, 2, 3, 2, 2, 3))
    X = points(c, 9000, seed=1)
    np.testing.assert_allclose(c.evaluate_batch(X), reference(c)(X), atol=1e-12, rtol=0)


def test_outside_the_universe_evaluates_at_the_clipped_point():
    c = random_controller(9, (3, 3))
    X = points(c, 100, seed=2, margin=50.0)
    expected = reference(c)(clip(c, X))
    np.testing.assert_allclose(c.evaluate_batch(X), expected, atol=1e-12, rtol=0)
    np.testing.assert_allclose([c.evaluate(x) for x in X[:30]], expected[:30], atol=1e-12)


@pytest.mark.parametrize("orders", [(2,), (3, 3), (4, 2, 3), (3, 3, 3, 3)])
def test_firing_strengths_sum_to_one_and_reproduce_evaluate(orders):
    c = random_controller(3, orders)
    for x in points(c, 50, seed=4, margin=1.0):
        f = c.firing(x)
        assert isinstance(f, Firing)
        assert f.index.shape == f.weight.shape == (int(np.prod(orders)),)
        assert len(set(f.index.tolist())) == f.index.size  # distinct vertices
        assert np.all(f.weight >= -1e-15)
        assert f.weight.sum() == pytest.approx(1.0, abs=1e-13)
        assert np.dot(c.flat_vertices[f.index], f.weight) == pytest.approx(c.evaluate(x),
                                                                          abs=1e-13)


def test_firing_touches_only_the_active_block():
    c = random_controller(8, (3, 3, 3))
    x = points(c, 1, seed=0)[0]
    f = c.firing(x)
    # a vertex outside the firing does not change the output; one inside does
    outside = np.setdiff1d(np.arange(c.vertices.size), f.index)[0]
    y0 = c.evaluate(x.tolist())
    c.flat_vertices[outside] += 100.0
    assert c.evaluate((x + 0.0).tolist()) == pytest.approx(y0, abs=1e-12)
    c.flat_vertices[f.index[np.argmax(f.weight)]] += 1.0
    assert c.evaluate(x.tolist()) - y0 == pytest.approx(f.weight.max(), abs=1e-12)


def test_in_place_vertex_changes_are_seen_by_the_next_evaluation():
    """The memo of the last point must not hide a learning update at the same point."""
    c = Controller.zeros("c", [Partition.uniform(-1.0, 1.0, 3)] * 2)
    x = [0.1, -0.2]
    assert c.evaluate(x) == 0.0
    c.vertices += 2.0
    assert c.evaluate(x) == pytest.approx(2.0)


def test_constant_vertices_give_a_constant_output():
    c = random_controller(1, (3, 4, 2))
    c.vertices = np.full(c.shape, -0.75)
    X = points(c, 50, seed=0, margin=3.0)
    np.testing.assert_allclose(c.evaluate_batch(X), -0.75, atol=1e-14)


def test_expand_marginal_copies_the_nearest_core_neighbour():
    parts = [Partition.uniform(-1.0, 1.0, 3, 3), Partition.uniform(0.0, 1.0, 2, 2)]
    core = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    full = expand_marginal(core, parts)
    assert full.shape == (5, 2)
    np.testing.assert_array_equal(full, [[1, 2], [1, 2], [3, 4], [5, 6], [5, 6]])
    # a full-shape array keeps its core and overwrites its marginal vertices
    noisy = full + np.array([[9.0], [0.0], [0.0], [0.0], [9.0]])
    np.testing.assert_array_equal(expand_marginal(noisy, parts), full)
    with pytest.raises(ValueError, match="shape"):
        expand_marginal(np.zeros((4, 2)), parts)


def test_vertices_from_rules_writes_marginal_values_over_the_copies():
    parts = [Partition.uniform(0.0, 1.0, 3, 3), Partition.uniform(0.0, 1.0, 3, 5)]  # 5 x 7
    written = {(1, 2): 1.0, (3, 4): 2.0, (0, 6): -5.0, (4, 3): 7.0}
    v = vertices_from_rules(written, parts)
    core = np.zeros((3, 3))
    core[0, 0], core[2, 2] = 1.0, 2.0
    expected = expand_marginal(core, parts)
    expected[0, 6], expected[4, 3] = -5.0, 7.0  # written marginal vertices keep their value
    assert np.array_equal(v, expected)
    assert v[4, 4] == 2.0 and v[0, 5] == 0.0  # copies come from the core, never a marginal one
    with pytest.raises(ValueError, match="outside the vertices' shape"):
        vertices_from_rules({(5, 0): 1.0}, parts)
    with pytest.raises(ValueError, match="outside"):
        vertices_from_rules({(-1, 0): 1.0}, parts)


def test_core_mask():
    parts = [Partition.uniform(-1.0, 1.0, 3, 3), Partition.uniform(0.0, 1.0, 2, 2)]
    mask = Controller.zeros("m", parts).core_mask()
    assert mask.shape == (5, 2)
    np.testing.assert_array_equal(mask[:, 0], [False, True, True, True, False])
    assert mask.sum() == 3 * 2


def test_linear_core_rules_give_a_linear_surface_inside():
    """Order 2 on uniform knots interpolates its vertices: vertices = x gives y = x."""
    p = Partition.uniform(-2.0, 2.0, 5, 2)
    c = Controller("lin", [p], np.array(p.inner))
    xs = np.linspace(-2.0, 2.0, 41)
    np.testing.assert_allclose(c.evaluate_batch(xs), xs, atol=1e-14)


def test_bad_input_gives_clear_errors():
    c = random_controller(2, (3, 3))
    with pytest.raises(ValueError, match="takes 2 inputs"):
        c.evaluate([1.0])
    with pytest.raises(ValueError, match="NaN"):
        c.evaluate([np.nan, 0.0])
    with pytest.raises(ValueError, match="takes points of 2 inputs"):
        c.evaluate_batch(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        Controller("bad", c.partitions, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="1 to 6 inputs"):
        Controller.zeros("many", [Partition.uniform(0.0, 1.0, 2, 2)] * 7)
    with pytest.raises(ValueError, match="finite"):
        Controller("nan", c.partitions, np.full(c.shape, np.nan))


def test_controller_is_plain_data():
    c = random_controller(4, (3, 2))
    d = Controller.from_dict(c.to_dict())
    assert d == c and d is not c
    d.flat_vertices[0] += 1e-9
    assert d != c
    e = c.copy()
    e.vertices[0, 0] = 123.0
    assert c.vertices[0, 0] != 123.0  # copies never share vertices
    assert "Controller('c'" in repr(c)


def test_surface_over_two_inputs():
    c = random_controller(6, (3, 3, 3))
    gx, gy, z = c.surface((0, 2), at=[0.0, 1.0, 0.0], n=11)
    assert z.shape == (11, 11)
    assert z[3, 7] == pytest.approx(c.evaluate([gx[3], 1.0, gy[7]]), abs=1e-12)


@pytest.mark.parametrize("orders", [(5,), (6, 2), (3, 2, 3, 2, 2), (3, 2, 3, 2, 2, 3), (2,) * 6],
                         ids=lambda o: "k" + "".join(map(str, o)))
def test_single_point_kernel_for_high_orders_and_many_inputs(orders):
    """The generated kernel is unrolled per shape, and batches use its interval tables: check
    the shapes the other tests miss."""
    c = random_controller(11 + len(orders), orders)
    X = points(c, 30, seed=3, margin=2.0)
    expected = reference(c)(clip(c, X))
    np.testing.assert_allclose([c.evaluate(x) for x in X], expected, atol=1e-12, rtol=0)
    np.testing.assert_allclose(c.evaluate_batch(X), expected, atol=1e-12, rtol=0)
    f = c.firing(X[0])
    assert np.dot(c.flat_vertices[f.index], f.weight) == pytest.approx(expected[0], abs=1e-12)


def test_the_memo_sees_a_list_changed_in_place():
    c = random_controller(12, (3, 3))
    x = [1.0, -2.0]
    y0 = c.evaluate(x)
    x[0] = -7.0
    assert c.evaluate(x) == pytest.approx(float(reference(c)(np.array(x))[()]), abs=1e-12)
    assert c.evaluate(x) != y0
    with pytest.raises(ValueError, match="input 1 is NaN"):
        c.evaluate([0.0, float("nan")])
    with pytest.raises(ValueError, match="numbers"):
        c.evaluate(["a", 0.0])
