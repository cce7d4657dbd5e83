"""A partition of one input universe [lo, hi] into B-spline basis functions (linguistic terms)."""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from skilllang.fuzzy.bspline import basis_in_span_batch, horner_rows, span_polynomials

MIN_RELATIVE_WIDTH = 1e-12  # narrowest knot interval, relative to the universe
MAX_MAGNITUDE = 1e30  # |knot| bound (SI values): the widest width^5 stays a finite float


def virtual_spacings(spacings: Sequence[float], count: int) -> list[float]:
    """Spacings of the `count` virtual knots beyond one end: the inner spacings mirrored.

    The j-th virtual interval out from the end copies the j-th inner interval in from it; when
    the universe has fewer intervals than needed, the innermost available spacing repeats.
    """
    return [spacings[min(j, len(spacings) - 1)] for j in range(count)]


def extend_knots(inner: Sequence[float], order: int) -> np.ndarray:
    """Full knot vector: `inner` (lo..hi) plus order-1 virtual knots mirrored beyond each end."""
    h = np.diff(np.asarray(inner, dtype=float))
    n_ext = order - 1
    left = inner[0] - np.cumsum(virtual_spacings(list(h), n_ext))[::-1]
    right = inner[-1] + np.cumsum(virtual_spacings(list(h[::-1]), n_ext))
    return np.concatenate([left, np.asarray(inner, dtype=float), right])


@dataclass(frozen=True, eq=False)
class Partition:
    """Basis functions of order k on knots inside [lo, hi], with virtual terms at each end.

    `inner` holds the knots inside the universe, ends included (strictly increasing). The full
    knot vector adds k-1 virtual knots beyond each end. Basis function i is non-zero on
    (knots[i], knots[i+k]); all n_basis = intervals + k - 1 of them touch [lo, hi]. The first and
    last (k-1)//2 are virtual terms (no name in the skill); the rest are core terms, bound in
    order to the names a user writes. x outside [lo, hi] is clipped to the universe.
    """

    inner: tuple[float, ...]
    order: int = 3
    knots: np.ndarray = field(init=False, repr=False)
    _t: list[float] = field(init=False, repr=False)
    # per interval: polynomial rows of the k active bases in the local coordinate u in [0, 1]
    _rows: tuple[tuple[tuple[float, ...], ...], ...] = field(init=False, repr=False)
    _inv_h: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.order, int | np.integer) or self.order < 2:
            raise ValueError(f"partition order must be an integer >= 2, got {self.order!r}")
        inner = tuple(float(v) for v in self.inner)
        if len(inner) < 2:
            raise ValueError(f"a partition needs at least 2 knots (lo and hi), got {len(inner)}")
        if not all(np.isfinite(inner)):
            raise ValueError(f"partition knots must be finite, got {inner}")
        # the basis multiplies up to five interval widths: beyond this they overflow a float
        if max(abs(inner[0]), abs(inner[-1])) > MAX_MAGNITUDE:
            raise ValueError(f"partition knots must lie within ±{MAX_MAGNITUDE:g} (SI), got "
                             f"{inner[0]:g} … {inner[-1]:g}")
        if any(b <= a for a, b in zip(inner, inner[1:], strict=False)):
            raise ValueError(f"partition knots must be strictly increasing, got {inner}")
        # the basis divides by interval widths: one below 1e-12 of the universe is a typo, and
        # a subnormal one would overflow to inf
        widths = np.diff(inner)
        narrowest = float(widths.min())
        if narrowest < MIN_RELATIVE_WIDTH * (inner[-1] - inner[0]):
            raise ValueError(f"knot intervals must be at least {MIN_RELATIVE_WIDTH:g} of the "
                             f"universe's width, got one of {narrowest:g}")
        knots = extend_knots(inner, self.order)
        knots.setflags(write=False)
        object.__setattr__(self, "inner", inner)
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "_t", knots.tolist())
        degree = self.order - 1
        rows = tuple(tuple(tuple(r) for r in span_polynomials(self._t, j + degree, degree).tolist())
                     for j in range(len(inner) - 1))
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_inv_h", tuple((1.0 / widths).tolist()))

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_knots(cls, knots: Sequence[float], order: int = 3) -> Partition:
        """Partition on explicit knots inside [lo, hi] (ends included, strictly increasing)."""
        return cls(tuple(knots), order)

    @classmethod
    def uniform(cls, lo: float, hi: float, n_terms: int, order: int = 3) -> Partition:
        """Uniform knots on [lo, hi] giving exactly `n_terms` core terms."""
        if not isinstance(order, int | np.integer) or order < 2:
            raise ValueError(f"partition order must be an integer >= 2, got {order!r}")
        if not lo < hi:
            raise ValueError(f"partition universe needs lo < hi, got lo={lo}, hi={hi}")
        if not isinstance(n_terms, int | np.integer):
            raise ValueError(f"the number of terms must be an integer, got {n_terms!r}")
        n_intervals = n_terms - core_terms_per_interval_offset(order)
        if n_terms < 2 or n_intervals < 1:
            raise ValueError(f"a partition of order {order} needs at least 2 terms, got {n_terms}")
        return cls(tuple(np.linspace(lo, hi, n_intervals + 1).tolist()), order)

    # -- shape ------------------------------------------------------------------------------

    @property
    def lo(self) -> float:
        return self.inner[0]

    @property
    def hi(self) -> float:
        return self.inner[-1]

    @property
    def n_intervals(self) -> int:
        return len(self.inner) - 1

    @property
    def n_basis(self) -> int:
        return self.n_intervals + self.order - 1

    @property
    def n_virtual(self) -> int:
        return virtual_per_end(self.order)

    @property
    def n_core(self) -> int:
        return self.n_basis - 2 * self.n_virtual

    @property
    def core_range(self) -> range:
        return range(self.n_virtual, self.n_virtual + self.n_core)

    # -- evaluation -------------------------------------------------------------------------

    def span_of(self, x: float) -> tuple[float, int]:
        """(clipped x, local interval index 0..n_intervals-1); hi belongs to the last interval."""
        xf = float(x)
        if xf != xf:
            raise ValueError("partition input is NaN")
        xc = min(max(xf, self.inner[0]), self.inner[-1])
        j = bisect.bisect_right(self.inner, xc) - 1
        return xc, min(j, len(self.inner) - 2)

    def basis_list(self, x: float) -> tuple[int, list[float]]:
        """`basis` with a plain list of floats: k Horner steps on the span's polynomials."""
        xc, j = self.span_of(x)
        u = (xc - self.inner[j]) * self._inv_h[j]
        return j, horner_rows(self._rows[j], u)

    def basis(self, x: float) -> tuple[int, np.ndarray]:
        """(first_index, values[k]): the k non-zero basis functions at x are first..first+k-1."""
        first, values = self.basis_list(x)
        return first, np.array(values)

    def basis_batch(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised `basis`: xs (n,) -> first indices (n,) int, values (n, k)."""
        x = np.asarray(xs, dtype=float).reshape(-1)
        if np.isnan(x).any():
            raise ValueError("partition input contains NaN")
        x = np.clip(x, self.lo, self.hi)
        inner = np.asarray(self.inner)
        j = np.clip(np.searchsorted(inner, x, side="right") - 1, 0, self.n_intervals - 1)
        values = basis_in_span_batch(self.knots, j + self.order - 1, x, self.order - 1)
        return j, values

    def basis_matrix(self, xs: np.ndarray) -> np.ndarray:
        """Dense (n, n_basis) matrix of all basis values at xs (for plots and tests)."""
        first, values = self.basis_batch(xs)
        out = np.zeros((first.shape[0], self.n_basis))
        rows = np.arange(first.shape[0])[:, None]
        out[rows, first[:, None] + np.arange(self.order)] = values
        return out

    def support(self, i: int) -> tuple[float, float]:
        """(a, b): the knot interval where basis function i is non-zero."""
        if not 0 <= i < self.n_basis:
            raise IndexError(f"basis index {i} out of range 0..{self.n_basis - 1}")
        return self._t[i], self._t[i + self.order]

    def peak(self, i: int) -> float:
        """Where term i is largest on [lo, hi] (the centre of a core term, for display)."""
        a, b = self.support(i)
        xs = np.linspace(max(a, self.lo), min(b, self.hi), 201)
        return float(xs[np.argmax(self.basis_matrix(xs)[:, i])])

    # -- plain data -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, object]:
        return {"knots": list(self.inner), "order": self.order}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Partition:
        return cls(tuple(data["knots"]), int(data["order"]))  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Partition):
            return NotImplemented
        return self.inner == other.inner and self.order == other.order

    def __hash__(self) -> int:
        return hash((self.inner, self.order))


def virtual_per_end(order: int) -> int:
    """Virtual terms beyond each end of a partition of this order: (k - 1) // 2."""
    return (order - 1) // 2


def core_terms_per_interval_offset(order: int) -> int:
    """n_core - n_intervals for a given order: (k - 1) - 2 * ((k - 1) // 2), i.e. 0 or 1."""
    return (order - 1) - 2 * virtual_per_end(order)
