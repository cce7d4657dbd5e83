"""Single-point kernels: straight-line Python, generated per controller shape, for evaluate().

A control cycle evaluates one point, so the cost is interpreter overhead, not arithmetic. The
generic loop over inputs (zip, tuple unpacking per input, Kronecker comprehensions) costs about
twice the arithmetic it does. `make_kernel` writes, once per controller, the same steps
unrolled for that controller's number of inputs and orders, with the knot tables bound as
constants, and compiles it. The generated function is pure: it maps the input list to the
active block (flat base index, corner, weight factors wa and wb, wa (x) wb being the firing
strengths) and reads nothing that can change. `kernel_source` gives its text.

Each float operation costs an object allocation in CPython, so the kernel does as few as it
can: the first and last basis of an interval are single monomials, alpha (1 - u)^p and
beta u^p (only one term of the Cox-de Boor recursion survives at the ends of the support),
one middle basis is 1 - the others (partition of unity), and only the rest run Horner. The
weight factors reach numpy as struct.pack bytes wrapped by np.frombuffer / np.ndarray, cheaper
than np.array on a tuple of floats; wa comes out as an (nA, 1) column, the shape the learning
update's outer product wants.
"""

from __future__ import annotations

import struct
from bisect import bisect_right
from collections.abc import Callable, Sequence
from functools import cache
from itertools import product
from math import prod
from typing import NamedTuple

import numpy as np

from skilllang.fuzzy.bspline import span_polynomials
from skilllang.fuzzy.partition import Partition


class Active(NamedTuple):
    """The active block at a point: flat index of its first vertex, corner interval indices,
    and weight factors wa (first q//2 inputs) and wb (the rest) with firing = wa (x) wb."""

    base: int
    corner: tuple[int, ...]
    wa: np.ndarray  # (k_1 * .. * k_h, 1) float64 column, read-only
    wb: np.ndarray  # (k_h+1 * .. * k_q,) float64, read-only


class NaNInput(ValueError):
    """Input `index` of a single point is NaN (the controller adds its name to the message)."""

    def __init__(self, index: int) -> None:
        super().__init__(f"input {index} is NaN")
        self.index = index


def _kronecker_terms(names: list[list[str]], out: str) -> tuple[list[str], list[str]]:
    """Lines naming the partial C-order Kronecker products of the factors, and the expressions
    of the last level (the last factor varies fastest)."""
    if not names:
        return [], ["1.0"]
    lines: list[str] = []
    current = names[0]
    for level, factor in enumerate(names[1:-1], start=1):  # partial products, named
        nxt = []
        for a, b in product(current, factor):
            name = f"{out}{level}_{len(nxt)}"
            lines.append(f"    {name} = {a} * {b}")
            nxt.append(name)
        current = nxt
    if len(names) > 1:  # the last level goes straight into the pack call
        current = [f"{a} * {b}" for a, b in product(current, names[-1])]
    return lines, current


def _basis_lines(j: int, k: int) -> tuple[list[str], list[str]]:
    """Lines computing input j's k basis values w{j}_0.. from the interval row, and the row's
    field names: t (left knot), ih (1 / width), b (i * stride), then per-order coefficients."""
    p = k - 1
    if k == 2:  # hat functions: 1 - u and u exactly
        return [f"    w{j}_0 = 1.0 - u", f"    w{j}_1 = u"], []
    horner_rows = range(1, k - 2)  # basis k-2 is 1 - the others
    coeffs = [f"c{r}_{m}" for r in horner_rows for m in range(k)]
    lines = ["    v = 1.0 - u",
             f"    w{j}_0 = al{' * v' * p}",
             f"    w{j}_{k - 1} = be{' * u' * p}"]
    for r in horner_rows:
        row = [f"c{r}_{m}" for m in range(k)]
        horner = row[-1]
        for c in reversed(row[:-1]):
            horner = f"{c} + u * ({horner})"
        lines.append(f"    w{j}_{r} = {horner}")
    others = [f"w{j}_{r}" for r in range(k) if r != k - 2]
    lines.append(f"    w{j}_{k - 2} = 1.0 - {' - '.join(others)}")
    return lines, ["al", *coeffs, "be"]


@cache  # pure in its arguments: the text for one (orders, half) shape
def kernel_source(orders: tuple[int, ...], half: int) -> str:
    """Python source of `kernel(xs)` for inputs of these orders, split after `half` inputs."""
    q = len(orders)
    lines = ["def kernel(xs):", f"    {', '.join(f'x{j}' for j in range(q))}, = xs"]
    weights: list[list[str]] = []
    for j, k in enumerate(orders):
        basis, fields = _basis_lines(j, k)
        lines += [
            f"    if not lo{j} <= x{j} <= hi{j}:  # clip to the universe; NaN fails both",
            f"        if x{j} != x{j}:",
            f"            raise NaNInput({j})",
            f"        x{j} = lo{j} if x{j} < lo{j} else hi{j}",
            # the interior knots only: hi falls in the last interval, no clamp needed
            f"    i{j} = bisect_right(cuts{j}, x{j})",
            f"    {', '.join(['t', 'ih', f'b{j}', *fields])}, = rows{j}[i{j}]",
            f"    u = (x{j} - t) * ih",
            *basis,
        ]
        weights.append([f"w{j}_{r}" for r in range(k)])
    a_lines, a_terms = _kronecker_terms(weights[:half], "wa")
    b_lines, b_terms = _kronecker_terms(weights[half:], "wb")
    lines += a_lines + b_lines
    lines.append(f"    wa = ndarray(shape_a, float64, pack_a({', '.join(a_terms)}))")
    lines.append(f"    wb = frombuffer(pack_b({', '.join(b_terms)}))")
    base = " + ".join(f"b{j}" for j in range(q))
    corner = ", ".join(f"i{j}" for j in range(q))
    lines.append(f"    return tuple_new(Active, ({base}, ({corner},), wa, wb))")
    return "\n".join(lines) + "\n"


def interval_rows(p: Partition, stride: int) -> list[tuple[float, ...]]:
    """Per interval of p, the constants the kernel unpacks: left knot, 1 / width, the
    interval's share of the flat base index, then (order >= 3) alpha, the Horner
    coefficients of the bases that need them, beta."""
    t = p.knots.tolist()
    k = p.order
    deg = k - 1
    rows = []
    for i in range(p.n_intervals):
        s = i + deg  # the knot span of interval i
        h = t[s + 1] - t[s]
        row: list[float] = [t[s], 1.0 / h, i * stride]
        if k > 2:
            # N_{s-p} = (t_{s+1} - x)^p / prod_r (t_{s+1} - t_{s+1-r}) and
            # N_s = (x - t_s)^p / prod_r (t_{s+r} - t_s), in u = (x - t_s) / h
            alpha = h ** deg / prod(t[s + 1] - t[s + 1 - r] for r in range(1, k))
            beta = h ** deg / prod(t[s + r] - t[s] for r in range(1, k))
            poly = span_polynomials(t, s, deg)
            row += [alpha, *(c for r in range(1, k - 2) for c in poly[r].tolist()), beta]
        rows.append(tuple(row))
    return rows


def make_kernel(partitions: Sequence[Partition], strides: Sequence[int], half: int
                ) -> Callable[[Sequence[float]], Active]:
    """The compiled kernel for these partitions: xs (plain floats, one per input) -> Active.

    `strides` are the flat C-order strides of the vertex array (in elements). Raises NaNInput
    for a NaN input and ValueError when xs has the wrong length.
    """
    orders = tuple(p.order for p in partitions)
    n_a, n_b = prod(orders[:half]), prod(orders[half:])
    namespace: dict[str, object] = {
        "bisect_right": bisect_right, "NaNInput": NaNInput, "frombuffer": np.frombuffer,
        "ndarray": np.ndarray, "float64": np.dtype(np.float64), "shape_a": (n_a, 1),
        "pack_a": struct.Struct(f"{n_a}d").pack, "pack_b": struct.Struct(f"{n_b}d").pack,
        # tuple.__new__ directly: Active(...) would run NamedTuple's Python-level __new__
        "tuple_new": tuple.__new__, "Active": Active,
    }
    for j, (p, stride) in enumerate(zip(partitions, strides, strict=True)):
        namespace.update({f"lo{j}": p.lo, f"hi{j}": p.hi, f"cuts{j}": list(p.inner[1:-1]),
                          f"rows{j}": interval_rows(p, int(stride))})
    exec(_compiled(orders, half), namespace)  # noqa: S102  # our own generated source
    kernel = namespace["kernel"]
    return kernel  # type: ignore[return-value]


@cache
def _compiled(orders: tuple[int, ...], half: int) -> object:
    return compile(kernel_source(orders, half), f"<skilllang kernel {orders}>", "exec")
