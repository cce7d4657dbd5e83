"""Tensor-product B-spline fuzzy controller: plain data (partitions, vertices) plus evaluation.

With product as AND and centroid defuzzification over singleton outputs, a rule base whose
input terms are B-spline bases is exactly the hypersurface

    y(x) = sum_{i1..iq} d_{i1..iq} * prod_j N_{j,ij}(x_j)

and since each basis is a partition of unity the centroid's denominator is 1. For any x only
the k_1 * ... * k_q vertices of the active block have non-zero weight; evaluation and learning
touch only those.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np

from skilllang.fuzzy.partition import Partition

MAX_INPUTS = 6
BATCH_CHUNK = 4096  # points per vectorised block: keeps the (n, k^q) temporaries cache-sized


@dataclass(frozen=True)
class Firing:
    """Firing strengths of the active rules: flat vertex indices and their weights (sum 1)."""

    index: np.ndarray  # (k^q,) int64 indices into controller.vertices.ravel()
    weight: np.ndarray  # (k^q,) float64


def block_offsets(shape: Sequence[int], orders: Sequence[int]) -> np.ndarray:
    """Flat C-order offsets of the active block's vertices relative to its first corner."""
    strides = np.cumprod((1, *shape[::-1]))[:-1][::-1]
    grids = np.meshgrid(*[np.arange(k) * s for k, s in zip(orders, strides, strict=True)],
                        indexing="ij")
    return np.sum(grids, axis=0).reshape(-1).astype(np.int64)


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
        self._offsets = block_offsets(self.shape, self._orders)
        self._parts = tuple(zip(partitions, self._strides, strict=True))

    @classmethod
    def zeros(cls, name: str, partitions: Sequence[Partition]) -> Controller:
        return cls(name, partitions, np.zeros(tuple(p.n_basis for p in partitions)))

    # -- data -------------------------------------------------------------------------------

    @property
    def vertices(self) -> np.ndarray:
        return self._vertices

    @vertices.setter
    def vertices(self, value: np.ndarray) -> None:
        v = np.array(value, dtype=np.float64, order="C", copy=True)
        if v.shape != self.shape:
            raise ValueError(f"controller {self.name!r}: vertices of shape {v.shape}, "
                             f"the partitions need {self.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"controller {self.name!r}: vertices must be finite")
        self._vertices = v
        self._flat = v.reshape(-1)  # a view: updates through it change `vertices`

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

    def _check_point(self, x: Sequence[float]) -> None:
        if len(x) != len(self._parts):
            raise ValueError(f"controller {self.name!r} takes {len(self._parts)} inputs, "
                             f"got {len(x)}")

    def firing(self, x: Sequence[float]) -> Firing:
        """The active rules at x: flat vertex indices and product firing strengths."""
        if len(x) != len(self._parts):
            self._check_point(x)
        base = 0
        weight: list[float] = [1.0]
        for (p, stride), xj in zip(self._parts, x, strict=True):
            first, values = p.basis_list(xj)
            base += first * stride
            weight = [w * b for w in weight for b in values]
        return Firing(self._offsets + base, np.array(weight))

    def evaluate(self, x: Sequence[float]) -> float:
        """y(x): the weighted sum of the k^q active vertices."""
        if len(x) != len(self._parts):
            self._check_point(x)
        base = 0
        weight: list[float] = [1.0]
        for (p, stride), xj in zip(self._parts, x, strict=True):
            first, values = p.basis_list(xj)
            base += first * stride
            weight = [w * b for w in weight for b in values]
        return float(np.dot(self._flat[self._offsets + base], weight))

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
        base = np.zeros(n, dtype=np.int64)
        weight = np.ones((n, 1))
        for j, (p, stride) in enumerate(self._parts):
            first, values = p.basis_batch(X[:, j])
            base += first * stride
            weight = (weight[:, :, None] * values[:, None, :]).reshape(n, -1)
        vals = self._flat[base[:, None] + self._offsets[None, :]]
        return np.einsum("ij,ij->i", vals, weight)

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


def rule_index(controller: Controller, terms: Sequence[int]) -> int:
    """Flat vertex index of the rule with basis indices `terms` (one per input)."""
    return int(np.ravel_multi_index(tuple(terms), controller.shape))


def all_rules(controller: Controller) -> list[tuple[int, ...]]:
    """Every basis-index tuple of the controller, in flat (C) order."""
    return list(product(*[range(n) for n in controller.shape]))
