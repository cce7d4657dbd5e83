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


def span_polynomials(t: list[float], span: int, degree: int) -> np.ndarray:
    """Coefficients c[r, m] with N_{span-degree+r}(x) = sum_m c[r, m] * u**m on the span.

    u = (x - t_span) / (t_{span+1} - t_span) is the local coordinate in [0, 1]. Same recursion
    as `basis_in_span`, run on polynomials in u; it lets a scalar evaluation be k Horner steps.
    """
    P = np.polynomial.polynomial
    h = t[span + 1] - t[span]
    ts = t[span]
    values = [np.array([1.0])]
    for j in range(1, degree + 1):
        saved = np.array([0.0])
        new: list[np.ndarray] = []
        for r in range(j):
            # right[r+1] + left[j-r] is a knot difference: a constant, never zero
            den = t[span + r + 1] - t[span + 1 - j + r]
            temp = values[r] / den
            right = np.array([t[span + r + 1] - ts, -h])  # t_{s+r+1} - x
            left = np.array([ts - t[span + 1 - j + r], h])  # x - t_{s+1-j+r}
            new.append(P.polyadd(saved, P.polymul(right, temp)))
            saved = P.polymul(left, temp)
        new.append(saved)
        values = new
    out = np.zeros((degree + 1, degree + 1))
    for r, c in enumerate(values):
        out[r, : len(c)] = c
    return out


def horner_rows(rows: tuple[tuple[float, ...], ...], u: float) -> list[float]:
    """Evaluate each row's polynomial (ascending coefficients) at u, in plain floats."""
    out = []
    for row in rows:
        acc = row[-1]
        for c in row[-2::-1]:
            acc = acc * u + c
        out.append(acc)
    return out

