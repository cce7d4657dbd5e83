"""Single-point kernels: straight-line Python, generated per controller shape, for evaluate().

A control cycle evaluates one point, so the cost is interpreter overhead, not arithmetic. The
generic loop over inputs (zip, tuple unpacking per input, Kronecker comprehensions) costs about
twice the arithmetic it does. `make_kernel` writes, once per controller, the same Horner and
Kronecker steps unrolled for that controller's number of inputs and orders, with the knot
tables bound as constants, and compiles it. The generated function is pure: it maps the input
list to the active block (flat base index, corner, weight factors wa and wb, wa (x) wb being the
firing strengths) and reads nothing that can change. `kernel_source` gives its text.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable, Sequence
from functools import cache
from itertools import product
from typing import NamedTuple

import numpy as np

from skilllang.fuzzy.partition import Partition


class Active(NamedTuple):
    """The active block at a point: flat index of its first vertex, corner interval indices,
    and weight factors wa (first q//2 inputs) and wb (the rest) with firing = wa (x) wb."""

    base: int
    corner: tuple[int, ...]
    wa: np.ndarray  # (k_1 * .. * k_h,) float64
    wb: np.ndarray  # (k_h+1 * .. * k_q,)


class NaNInput(ValueError):
    """Input `index` of a single point is NaN (the controller adds its name to the message)."""

    def __init__(self, index: int) -> None:
        super().__init__(f"input {index} is NaN")
        self.index = index


def _kronecker_lines(names: list[list[str]], out: str) -> list[str]:
    """Lines building the C-order Kronecker product of the factors' names as tuple `out`,
    reusing partial products (the last factor varies fastest)."""
    if not names:
        return [f"    {out} = (1.0,)"]
    lines: list[str] = []
    current = names[0]
    for level, factor in enumerate(names[1:-1], start=1):  # partial products, named
        nxt = []
        for a, b in product(current, factor):
            name = f"{out}{level}_{len(nxt)}"
            lines.append(f"    {name} = {a} * {b}")
            nxt.append(name)
        current = nxt
    if len(names) > 1:  # the last level straight into the tuple
        current = [f"{a} * {b}" for a, b in product(current, names[-1])]
    lines.append(f"    {out} = ({', '.join(current)},)")
    return lines


@cache  # pure in its arguments: the text for one (orders, half) shape
def kernel_source(orders: tuple[int, ...], half: int) -> str:
    """Python source of `kernel(xs)` for inputs of these orders, split after `half` inputs."""
    q = len(orders)
    lines = ["def kernel(xs):", f"    {', '.join(f'x{j}' for j in range(q))}, = xs"]
    weights: list[list[str]] = []
    for j, k in enumerate(orders):
        # the last basis is 1 - the others (partition of unity): its coefficients go unread
        coeffs = [f"c{j}_{m}" for m in range((k - 1) * k)] + ["_"] * k
        lines += [
            f"    if not lo{j} <= x{j} <= hi{j}:  # clip to the universe; NaN fails both",
            f"        if x{j} != x{j}:",
            f"            raise NaNInput({j})",
            f"        x{j} = lo{j} if x{j} < lo{j} else hi{j}",
            f"    i{j} = bisect_right(inner{j}, x{j}, 0, n{j}) - 1  # hi is in the last interval",
            f"    u = (x{j} - inner{j}[i{j}]) * inv_h{j}[i{j}]",
            f"    {', '.join(coeffs)}, = rows{j}[i{j}]",
        ]
        names = []
        for r in range(k - 1):
            row = coeffs[r * k:(r + 1) * k]
            horner = row[-1]
            for c in reversed(row[:-1]):
                horner = f"{c} + u * ({horner})"
            names.append(f"w{j}_{r}")
            lines.append(f"    w{j}_{r} = {horner}")
        names.append(f"w{j}_{k - 1}")
        lines.append(f"    w{j}_{k - 1} = 1.0 - {' - '.join(names[:-1])}")
        weights.append(names)
    lines += _kronecker_lines(weights[:half], "wa")
    lines += _kronecker_lines(weights[half:], "wb")
    base = " + ".join(f"i{j} * s{j}" for j in range(q))
    corner = ", ".join(f"i{j}" for j in range(q))
    lines.append(f"    return tuple_new(Active, ({base}, ({corner},), array(wa), array(wb)))")
    return "\n".join(lines) + "\n"


def make_kernel(partitions: Sequence[Partition], strides: Sequence[int], half: int
                ) -> Callable[[Sequence[float]], Active]:
    """The compiled kernel for these partitions: xs (plain floats, one per input) -> Active.

    `strides` are the flat C-order strides of the vertex array (in elements). Raises NaNInput
    for a NaN input and ValueError when xs has the wrong length.
    """
    orders = tuple(p.order for p in partitions)
    namespace: dict[str, object] = {
        "bisect_right": bisect_right, "array": np.array, "NaNInput": NaNInput,
        # tuple.__new__ directly: Active(...) would run NamedTuple's Python-level __new__
        "tuple_new": tuple.__new__, "Active": Active,
    }
    for j, (p, stride) in enumerate(zip(partitions, strides, strict=True)):
        namespace.update({
            f"lo{j}": p.lo, f"hi{j}": p.hi, f"inner{j}": list(p.inner), f"n{j}": p.n_intervals,
            f"inv_h{j}": list(p._inv_h), f"rows{j}": list(p._flat_rows), f"s{j}": int(stride),
        })
    exec(_compiled(orders, half), namespace)  # noqa: S102  # our own generated source
    kernel = namespace["kernel"]
    return kernel  # type: ignore[return-value]


@cache
def _compiled(orders: tuple[int, ...], half: int) -> object:
    return compile(kernel_source(orders, half), f"<skilllang kernel {orders}>", "exec")
