"""B-spline basis functions of any order on a knot vector: scalar (plain floats) and batched.

Order k means degree p = k - 1. On a knot vector t, the basis N_{i,k} is defined by the
Cox-de Boor recursion

    N_{i,1}(x) = 1 if t_i <= x < t_{i+1} else 0
    N_{i,k}(x) = (x - t_i) / (t_{i+k-1} - t_i) * N_{i,k-1}(x)
               + (t_{i+k} - x) / (t_{i+k} - t_{i+1}) * N_{i+1,k-1}(x)

On the knot interval [t_s, t_{s+1}) exactly the k functions N_{s-p..s} are non-zero. Both
functions below evaluate them with the triangular scheme of Piegl & Tiller (The NURBS Book,
algorithm A2.2), which needs no division by zero for strictly increasing knots.
"""

from __future__ import annotations

import numpy as np


def basis_in_span(t: list[float], span: int, x: float, degree: int) -> list[float]:
    """Values of the degree+1 basis functions N_{span-degree..span} at x (plain floats).

    `span` is the index s of the knot interval [t_s, t_{s+1}); x outside it evaluates the
    polynomial piece of that interval (used at the right end of a universe and in tests).
    """
    values = [1.0]
    left = [0.0] * (degree + 1)
    right = [0.0] * (degree + 1)
    for j in range(1, degree + 1):
        left[j] = x - t[span + 1 - j]
        right[j] = t[span + j] - x
        saved = 0.0
        for r in range(j):
            temp = values[r] / (right[r + 1] + left[j - r])
            values[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        values.append(saved)
    return values


def basis_in_span_batch(t: np.ndarray, spans: np.ndarray, x: np.ndarray, degree: int) -> np.ndarray:
    """Vectorised `basis_in_span`: x and spans of shape (n,), result of shape (n, degree + 1)."""
    n = x.shape[0]
    values = np.empty((n, degree + 1))
    values[:, 0] = 1.0
    left = np.empty((degree + 1, n))
    right = np.empty((degree + 1, n))
    for j in range(1, degree + 1):
        left[j] = x - t[spans + 1 - j]
        right[j] = t[spans + j] - x
        saved = np.zeros(n)
        for r in range(j):
            temp = values[:, r] / (right[r + 1] + left[j - r])
            values[:, r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        values[:, j] = saved
    return values
