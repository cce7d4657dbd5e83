"""Names the language gives to generated things: the virtual end terms of an input."""

from __future__ import annotations


def virtual_term_names(n_virtual: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The virtual end terms' names, in basis order: `<lo>` / `<hi>`, or with two per side
    `<lo2>, <lo1>` / `<hi1>, <hi2>` (numbered outwards). Rules name them so too."""
    lo = tuple(f"<lo{n_virtual - j}>" if n_virtual > 1 else "<lo>" for j in range(n_virtual))
    hi = tuple(f"<hi{j + 1}>" if n_virtual > 1 else "<hi>" for j in range(n_virtual))
    return lo, hi
