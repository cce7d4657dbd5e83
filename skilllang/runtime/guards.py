"""Guards of phases and tasks as pure functions plus a small per-phase monitor with history."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from skilllang.compile.program import Comparison, Guard, SignalRef


def compare(value: float, op: Comparison, limit: float) -> bool:
    """`value op limit` for the comparisons a skill may write."""
    if op == "<":
        return value < limit
    if op == "<=":
        return value <= limit
    if op == ">":
        return value > limit
    if op == ">=":
        return value >= limit
    if op == "abs>":
        return abs(value) > limit
    if op == "abs<":
        return abs(value) < limit
    raise ValueError(f"unknown comparison {op!r}")


def window_cycles(window: float, period: float) -> int:
    """Number of control cycles spanned by an impulse window (at least one)."""
    return max(1, int(round(window / period)))


def impulse_jump(history: Sequence[float]) -> float:
    """Signed change of a signal across its window: s(t) - s(t - window)."""
    return float(history[-1] - history[0])


def impulse_fires(history: Sequence[float], size: int, op: Comparison, value: float) -> bool:
    """An impulse guard fires once the window is full and the jump across it passes `op value`."""
    if len(history) < size + 1:
        return False
    return compare(impulse_jump(history), op, value)


def mean_fires(history: Sequence[float], size: int, op: Comparison, value: float) -> bool:
    """A mean guard fires once the window holds `size` cycles and their mean passes `op value`
    (with "abs>" / "abs<" the size of the mean): noise and a vibration of about the window's
    period average out, a lasting change does not."""
    if len(history) < size:
        return False
    return compare(math.fsum(history) / len(history), op, value)


def stalled(commanded: Sequence[float], achieved: Sequence[float], min_ratio: float) -> bool:
    """A jam: over a full window the joint achieved less than `min_ratio` of the commanded turn."""
    want = abs(math.fsum(commanded))
    if want <= 0.0:
        return False
    return abs(math.fsum(achieved)) < min_ratio * want


@dataclass
class GuardMonitor:
    """Watches a list of guards over one phase (the histories restart with the phase)."""

    guards: tuple[Guard, ...]
    period: float
    _history: list[list[deque[float]]] = field(default_factory=list)
    _parts: list[tuple[Guard, ...]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._parts = [g.parts() for g in self.guards]  # built once, read every cycle
        self.reset()

    def reset(self) -> None:
        # one history per condition: a guard's `and` parts keep their own windows
        self._history = [[deque(maxlen=history_length(part, self.period)) for part in parts]
                         for parts in self._parts]

    def check(self, read: Callable[[SignalRef], float], phase_time: float) -> Guard | None:
        """Feed this cycle's signals; return the guard that fires, if any: the first fail
        guard that fires, else the first other one (a failure seen in the same cycle as a
        success wins). A guard with `and` parts fires when all of them hold this cycle."""
        fired: Guard | None = None
        for guard, parts, hists in zip(self.guards, self._parts, self._history, strict=True):
            # every part is fed every cycle (no short cut), so each history stays complete
            hits = [part_holds(part, hist, read, phase_time)
                    for part, hist in zip(parts, hists, strict=True)]
            if all(hits) and (fired is None or (guard.outcome == "fail"
                                                and fired.outcome != "fail")):
                fired = guard
        return fired


def history_length(part: Guard, period: float) -> int:
    """Values a condition keeps: an impulse compares s(t) with s(t - window), so one more than
    the window's cycles; a mean averages the window's cycles; a sustained threshold counts
    the cycles of its window and the one that closes it."""
    n = window_cycles(part.window, period)
    return n if part.kind == "mean" else n + 1


def part_holds(part: Guard, hist: deque[float], read: Callable[[SignalRef], float],
               phase_time: float) -> bool:
    """One condition this cycle; `hist` is its own history (sustained threshold, impulse,
    mean)."""
    if part.kind == "timeout":
        return phase_time >= part.value
    assert part.signal is not None
    value = read(part.signal)
    if part.kind == "threshold":
        hit = compare(value, part.op, part.value)
        if part.window > 0.0:  # sustained: every cycle of the last window
            hist.append(1.0 if hit else 0.0)
            hit = len(hist) == hist.maxlen and all(hist)
        return hit
    hist.append(value)
    if part.kind == "mean":
        return mean_fires(hist, hist.maxlen, part.op, part.value)
    return impulse_fires(hist, hist.maxlen - 1, part.op, part.value)
