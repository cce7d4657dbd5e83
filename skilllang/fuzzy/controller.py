"""Tensor-product B-spline fuzzy controller: plain data (partitions, vertices) plus evaluation.

With product as AND and centroid defuzzification over singleton outputs, a rule base whose
input terms are B-spline bases is exactly the hypersurface

    y(x) = sum_{i1..iq} d_{i1..iq} * prod_j N_{j,ij}(x_j)

and since each basis is a partition of unity the centroid's denominator is 1. For any x only
the k_1 * ... * k_q vertices of the active block have non-zero weight; evaluation and learning
touch only those.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from skilllang.fuzzy.kernel import Active, NaNInput, interval_rows, make_kernel
from skilllang.fuzzy.partition import Partition

__all__ = ["Active", "Controller", "Firing", "active_block_offsets", "expand_marginal",
           "vertices_from_rules"]

MAX_INPUTS = 6
MAX_SEGMENTS = 1 << 16  # cached per-block vertex views (~100 bytes each)
BATCH_CHUNK = 16384  # points per vectorised block: bounds the (n, k^q) temporaries (~10 MB)


@dataclass(eq=False, slots=True)  # not frozen: a frozen __init__ costs ~1 us per cycle
class Firing:
    """Firing strengths of the active rules: flat vertex indices and their weights (sum 1)."""

    index: np.ndarray  # (k^q,) int64 indices into controller.vertices.ravel()
    weight: np.ndarray  # (k^q,) float64


class _Segments(dict):
    """flat[base:] views by block base index, made on first use and kept (up to MAX_SEGMENTS).

    A dict lookup instead of a slice: slicing makes a new view object each call (~0.3 us, a
    noticeable share of a single-point evaluation). Views share the vertices' memory, so
    in-place learning shows through.
    """

    def __init__(self, flat: np.ndarray) -> None:
        super().__init__()
        self._flat = flat

    def __missing__(self, base: int) -> np.ndarray:
        seg = self._flat[base:]
        if len(self) < MAX_SEGMENTS:
            self[base] = seg
        return seg


def _basis_columns(cuts: np.ndarray, table: np.ndarray, k: int, x: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Batch version of the kernel's basis step for one input: x (n,), clipped to the
    universe -> first basis index (n,) and the k basis values as rows (k, n).

    `table` holds kernel.interval_rows as columns (one row per field); gathering its columns
    by interval keeps every field contiguous over the points."""
    i = np.searchsorted(cuts, x, side="right")
    row = table.take(i, axis=1)
    u = (x - row[0]) * row[1]
    values = np.empty((k, x.shape[0]))
    if k == 2:
        np.subtract(1.0, u, out=values[0])
        values[1] = u
        return i, values
    p = k - 1
    v = 1.0 - u
    values[0] = row[3] * v ** p  # alpha (1 - u)^p
    values[k - 1] = row[-1] * u ** p  # beta u^p
    for r in range(1, k - 2):  # Horner on the middle bases' coefficients
        c = row[4 + (r - 1) * k: 4 + r * k]
        acc = c[-1]
        for m in range(k - 2, -1, -1):
            acc = acc * u + c[m]
        values[r] = acc
    # basis k-2 is 1 - the others (partition of unity), as in the kernel
    values[k - 2] = 1.0 - (values[:k - 2].sum(axis=0) + values[k - 1])
    return i, values


def active_block_offsets(shape: Sequence[int], orders: Sequence[int]) -> np.ndarray:
    """Flat C-order offsets of the active block's vertices relative to its first corner."""
    strides = np.cumprod((1, *shape[::-1]))[:-1][::-1]
    grids = np.meshgrid(*[np.arange(k) * s for k, s in zip(orders, strides, strict=True)],
                        indexing="ij")
    return np.sum(grids, axis=0).reshape(-1).astype(np.int64)


def base_view(vertices: np.ndarray, partitions: Sequence[Partition]) -> np.ndarray:
    """Read-only strided view B[s, r_1..r_q] = vertices.flat[s + sum_j r_j * stride_j]."""
    orders = tuple(p.order for p in partitions)
    item = vertices.itemsize
    strides = vertices.strides
    span = sum((k - 1) * s // item for k, s in zip(orders, strides, strict=True))
    return np.lib.stride_tricks.as_strided(vertices, shape=(vertices.size - span, *orders),
                                           strides=(item, *strides), writeable=False)


def expand_marginal(vertices: np.ndarray, partitions: Sequence[Partition]) -> np.ndarray:
    """Vertices with every marginal rule set to its nearest core neighbour (a new array).

    `vertices` has the full shape (n_basis per partition) or the core shape (n_core per
    partition); either way the result has the full shape. A marginal vertex is one with any
    index in a virtual term; its value copies the vertex with each index clamped to core_range.
    """
    v = np.asarray(vertices, dtype=float)
    full = tuple(p.n_basis for p in partitions)
    core = tuple(p.n_core for p in partitions)
    if v.shape == full:
        take = [np.clip(np.arange(p.n_basis), p.core_range.start, p.core_range.stop - 1)
                for p in partitions]
    elif v.shape == core:
        take = [np.clip(np.arange(p.n_basis) - p.n_virtual, 0, p.n_core - 1) for p in partitions]
    else:
        raise ValueError(f"vertices of shape {v.shape} fit neither the full shape {full} "
                         f"nor the core shape {core}")
    return np.ascontiguousarray(v[np.ix_(*take)]) if take else v.copy()


def vertices_from_rules(written: Mapping[tuple[int, ...], float],
                        partitions: Sequence[Partition]) -> np.ndarray:
    """Full-shape vertices from the values of written rules, keyed by basis-index tuple.

    Core vertices take their written value (0 when none is written); every marginal vertex
    copies its nearest core vertex (`expand_marginal`), except the written marginal ones, which
    keep their own value: copies come from the core only, so rule order never matters.
    """
    parts = tuple(partitions)
    full = tuple(p.n_basis for p in parts)
    core = np.zeros(tuple(p.n_core for p in parts))
    marginal: dict[tuple[int, ...], float] = {}
    for index, value in written.items():
        if len(index) != len(parts) or not all(0 <= i < n for i, n in zip(index, full,
                                                                           strict=False)):
            raise ValueError(f"rule index {index} is outside the vertices' shape {full}")
        inner = tuple(i - p.n_virtual for i, p in zip(index, parts, strict=True))
        if all(0 <= i < p.n_core for i, p in zip(inner, parts, strict=True)):
            core[inner] = value
        else:
            marginal[index] = value
    vertices = expand_marginal(core, parts)
    for index, value in marginal.items():
        vertices[index] = value
    return vertices


class Controller:
    """A single-output B-spline fuzzy controller with up to six inputs.

    `vertices` has shape (p.n_basis for p in partitions); its flattened C-order index is the
    one `Firing.index` uses. Learning mutates `vertices` in place.
    """

    def __init__(self, name: str, partitions: Sequence[Partition], vertices: np.ndarray) -> None:
        partitions = tuple(partitions)
        if not 1 <= len(partitions) <= MAX_INPUTS:
            raise ValueError(f"controller {name!r} needs 1 to {MAX_INPUTS} inputs, "
                             f"got {len(partitions)}")
        if not all(isinstance(p, Partition) for p in partitions):
            raise TypeError(f"controller {name!r}: partitions must be Partition objects")
        self.name = name
        self.partitions: tuple[Partition, ...] = partitions
        self.shape: tuple[int, ...] = tuple(p.n_basis for p in partitions)
        self.vertices = vertices  # validated by the property setter
        self._orders = tuple(p.order for p in partitions)
        self._strides = tuple(int(s) for s in np.cumprod((1, *self.shape[::-1]))[:-1][::-1])
        self._offsets = active_block_offsets(self.shape, self._orders)
        self._offsets.setflags(write=False)
        # The active block's weights are the Kronecker product wA (x) wB of the first `_half`
        # inputs' bases and the rest's; y = wA . (V_block(nA, nB) . wB) needs two small dots.
        self._half = len(partitions) // 2
        self._nA = int(np.prod(self._orders[: self._half]))
        self._nB = int(np.prod(self._orders[self._half:]))
        # straight-line code for this shape: xs -> Active (see kernel.py)
        self._kernel = make_kernel(partitions, self._strides, self._half)
        self._offsets_2d = self._offsets.reshape(self._nA, self._nB)
        # batches: per input the interior knots and the kernel's interval table as columns
        self._batch_tables = [(np.array(p.inner[1:-1]), np.array(interval_rows(p, 0)).T.copy(),
                               p.order) for p in partitions]
        self._lo = np.array([p.lo for p in partitions])
        self._hi = np.array([p.hi for p in partitions])
        self._last_key: list[float] | None = None  # memo of the last point's active block
        self._last_active: Active = Active(0, (), np.ones((1, 1)), np.ones(1))
        self._last_firing: Firing | None = None

    @classmethod
    def zeros(cls, name: str, partitions: Sequence[Partition]) -> Controller:
        return cls(name, partitions, np.zeros(tuple(p.n_basis for p in partitions)))

    # -- data -------------------------------------------------------------------------------

    @property
    def vertices(self) -> np.ndarray:
        return self._vertices

    @vertices.setter
    def vertices(self, value: np.ndarray) -> None:
        if value is getattr(self, "_vertices", None):  # `c.vertices += d` changed it in place
            return
        v = np.array(value, dtype=np.float64, order="C", copy=True)
        if v.shape != self.shape:
            raise ValueError(f"controller {self.name!r}: vertices of shape {v.shape}, "
                             f"the partitions need {self.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"controller {self.name!r}: vertices must be finite")
        self._vertices = v
        self._flat = v.reshape(-1)  # a view: updates through it change `vertices`
        self._segments = _Segments(self._flat)
        # read-only view: the k_1 x .. x k_q block starting at each flat index, for batches (a
        # view, so in-place learning shows through; np.take along axis 0 copies each block
        # without an (n, k^q) index array)
        self._blocks_by_base = base_view(v, self.partitions)

    @property
    def block_offsets(self) -> np.ndarray:
        """Flat offsets of the active block's vertices from its first corner (read-only)."""
        return self._offsets

    @property
    def n_inputs(self) -> int:
        return len(self.partitions)

    @property
    def flat_vertices(self) -> np.ndarray:
        """A writable flat view of `vertices` (the index space of `Firing.index`)."""
        return self._flat

    def core_mask(self) -> np.ndarray:
        """Boolean array of the vertices' shape: True where every index is a core term."""
        axes = [np.isin(np.arange(p.n_basis), list(p.core_range)) for p in self.partitions]
        mask = axes[0]
        for a in axes[1:]:
            mask = np.multiply.outer(mask, a)
        return mask

    def copy(self) -> Controller:
        return Controller(self.name, self.partitions, self._vertices)

    def to_dict(self) -> dict[str, object]:
        """Plain data (JSON-ready): name, partitions and the vertices as nested lists."""
        return {"name": self.name, "partitions": [p.to_dict() for p in self.partitions],
                "vertices": self._vertices.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Controller:
        parts = [Partition.from_dict(p) for p in data["partitions"]]  # type: ignore[union-attr]
        return cls(str(data["name"]), parts, np.asarray(data["vertices"], dtype=float))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Controller):
            return NotImplemented
        return (self.name == other.name and self.partitions == other.partitions
                and np.array_equal(self._vertices, other._vertices))

    __hash__ = None  # type: ignore[assignment]  # mutable vertices

    def __repr__(self) -> str:
        dims = " x ".join(f"{p.n_basis}(k={p.order})" for p in self.partitions)
        return (f"Controller({self.name!r}, {dims}, vertices in "
                f"[{self._vertices.min():.4g}, {self._vertices.max():.4g}])")

    # -- evaluation -------------------------------------------------------------------------

    def active(self, x: Sequence[float]) -> Active:
        """The active block at x: its flat base index, its corner and the two Kronecker
        factors of its weights. Memoised for the last point, because a control cycle
        evaluates and then learns at the same x."""
        # plain floats: arithmetic on numpy scalars is several times slower; a fresh list, so
        # a caller's later in-place change to x cannot make the memo stale
        key = x.tolist() if isinstance(x, np.ndarray) else list(x)
        return self._last_active if key == self._last_key else self._locate(key)

    def _locate(self, key: list[float]) -> Active:
        """Run the kernel on a new point and memoise its active block."""
        try:
            active = self._kernel(key)
        except NaNInput as err:
            raise ValueError(f"controller {self.name!r}: {err}") from None
        except (ValueError, TypeError):  # wrong length, or not numbers
            if len(key) != len(self.partitions):
                raise ValueError(f"controller {self.name!r} takes {len(self.partitions)} "
                                 f"inputs, got {len(key)}") from None
            raise ValueError(f"controller {self.name!r}: inputs must be numbers, "
                             f"got {key!r}") from None
        self._last_key = key
        self._last_firing = None
        self._last_active = active
        return active

    def firing(self, x: Sequence[float]) -> Firing:
        """The active rules at x: flat vertex indices and product firing strengths."""
        a = self.active(x)
        if self._last_firing is None:
            self._last_firing = Firing(self._offsets + a.base, (a.wa * a.wb).reshape(-1))
        # a fresh object each call: callers may keep it while the memo moves on
        f = self._last_firing
        return Firing(f.index, f.weight)

    def evaluate(self, x: Sequence[float]) -> float:
        """y(x): the weighted sum of the k^q active vertices."""
        key = x.tolist() if isinstance(x, np.ndarray) else list(x)  # as in active(), inlined
        a = self._last_active if key == self._last_key else self._locate(key)
        # the (nA, nB) block by fancy indexing from a view at its first vertex (cheaper than
        # take); block . wb first: this matrix-vector dot measured faster than wa . block
        # (nB,) . (nA, 1) gives a 1-element array; .item() is its Python float
        return self._segments[a.base][self._offsets_2d].dot(a.wb).dot(a.wa).item()

    def add_to_block(self, a: Active, scale: float) -> None:
        """vertices += scale * firing of block `a`, in place (a learning step)."""
        # the outer product by broadcasting the wa column: inside a control cycle this measured
        # cheaper than an (nA, 1) x (1, nB) BLAS dot (tight timeit loops suggest the opposite)
        self._segments[a.base][self._offsets_2d] += (scale * a.wa) * a.wb

    def weights_of(self, a: Active) -> np.ndarray:
        """Flat firing strengths of an active block (wa (x) wb)."""
        return (a.wa * a.wb).reshape(-1)

    def evaluate_batch(self, X: np.ndarray) -> np.ndarray:
        """y at each row of X (n, q), vectorised in blocks of BATCH_CHUNK points."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1 and self.n_inputs == 1:
            X = X[:, None]
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(f"controller {self.name!r} takes points of {self.n_inputs} inputs "
                             f"as an (n, {self.n_inputs}) array, got shape {X.shape}")
        out = np.empty(X.shape[0])
        for start in range(0, X.shape[0], BATCH_CHUNK):
            out[start:start + BATCH_CHUNK] = self._evaluate_block(X[start:start + BATCH_CHUNK])
        return out

    def _evaluate_block(self, X: np.ndarray) -> np.ndarray:
        n = X.shape[0]
        if np.isnan(X).any():
            raise ValueError(f"controller {self.name!r}: input contains NaN")
        X = np.minimum(np.maximum(X, self._lo), self._hi).T  # clipped, one row per input
        base = np.zeros(n, dtype=np.intp)
        wa = np.ones((1, n))  # Kronecker factors with the points along the last axis
        wb = np.ones((1, n))
        for j, (cuts, table, k) in enumerate(self._batch_tables):
            first, values = _basis_columns(cuts, table, k, X[j])
            base += first * self._strides[j]
            if j < self._half:
                wa = (wa[:, None, :] * values[None, :, :]).reshape(-1, n)
            else:
                wb = (wb[:, None, :] * values[None, :, :]).reshape(-1, n)
        blocks = np.take(self._blocks_by_base, base, axis=0).reshape(n, self._nA, self._nB)
        return np.einsum("ni,in->n", np.einsum("nij,jn->ni", blocks, wb), wa)

    def surface(self, axes: tuple[int, int], at: Sequence[float], n: int = 41
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Control surface over two inputs (others fixed at `at`): grids gx, gy and y (n, n)."""
        i, j = axes
        gx = np.linspace(self.partitions[i].lo, self.partitions[i].hi, n)
        gy = np.linspace(self.partitions[j].lo, self.partitions[j].hi, n)
        pts = np.tile(np.asarray(at, dtype=float), (n * n, 1))
        mx, my = np.meshgrid(gx, gy, indexing="ij")
        pts[:, i], pts[:, j] = mx.ravel(), my.ravel()
        return gx, gy, self.evaluate_batch(pts).reshape(n, n)

