"""Plain data of a compiled Program without source positions, to compare two compilations."""

from __future__ import annotations

import dataclasses

import numpy as np

from skilllang.fuzzy import Controller

# Where things are written, not what they do: `via` (the `do`s that inlined a phase) too, so
# a task using sequences hashes as the same task written out; and the warnings, which are
# about the source, never about what it compiles to.
IGNORED = frozenset({"span", "unit_span", "source_path", "source_hash", "via", "warnings"})
# Left out while empty, so that a skill written before they existed keeps its hash (and the
# vertex files saved from it stay loadable).
OMITTED_WHEN_EMPTY = frozenset({"also", "marginal_rules", "settle", "bound", "leak",
                                "leak_per", "deadzone"})


def digest(value: object) -> object:
    """Nested dicts/lists of a Program (or any part of it): spans, path and hash left out,
    controllers as their knots, orders and vertices."""
    if isinstance(value, Controller):
        return {"knots": [p.knots.tolist() for p in value.partitions],
                "order": [p.order for p in value.partitions],
                "vertices": np.asarray(value.vertices).tolist()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: digest(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name not in IGNORED
                and not (f.name in OMITTED_WHEN_EMPTY and not getattr(value, f.name))}
    if isinstance(value, dict):
        return {str(k): digest(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [digest(v) for v in value]
    if isinstance(value, frozenset | set):
        return sorted(value)
    return value
