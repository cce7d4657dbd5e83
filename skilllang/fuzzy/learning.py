"""On-line learning of controller vertices: rules (a), (b), (c), rate schedule, delay buffer.

With e(t) = F(t) - F_d and the cell's sign convention (sign = +1: a positive correction lowers
the measured force), each cycle moves the vertices fired by the inputs of `delay` cycles ago,
because the correction made then caused the force measured now:

    (a) dd_i = sign * eps * e(t) * N_i(x(t - delay))
    (b) dd_i = (sign * eps * e(t) - eps * gamma * z(t)^3) * N_i(x(t - delay))
    (c) dd_i = sign * eps * e(t) * N_i(x(t - delay))                  if e(t) * e(t-1) >= 0
        dd_i = -sign * eps_O * sum_{tau=1..T} e(t - tau) * N_i(x(t - tau - delay))  otherwise

With a `bound` B every learned vertex stays within [-B, B] and on the side of zero its written
value is on (`written_bounds`): the rules cannot tell a force error the loop caused from one an
outside vibration made, and under one they steepened a map to 1.7 mm a cycle or turned its
slope near zero the wrong way (docs/fuzzy.md, "Bounded learning").

With a `leak` sigma (sigma-modification of robust adaptive control) every cycle also pulls the
vertices fired by x(t - delay) back towards their written values w_i:

    dd_i += -sigma_t * N_i(x(t - delay)) * (d_i - w_i),    sigma_t = sigma * eps_t / eps

per firing, not per cycle over every vertex: a vertex forgets only where the map is used, at
the rate it learns there, so the balance of drive and leak, d_i - w_i = eps * E[e(t) | x(t -
delay) fires i] / sigma, does not depend on how often a region is visited (a per-cycle leak
would erase a region learned in one phase while another phase runs), and sigma_t follows the
rate's schedule so that the halving does not let the leak win over practice. A drive no map
removes (an outside vibration's lag-one correlation) then ends at a bounded offset from the
written map instead of growing; an error the map can remove still teaches, less fully. With
`leak_per` E_s the fraction is min(sigma_t * |e(t)| / E_s, 1) instead (the e-modification):
no leak while the error is nil, so a loop that has learned to hold its set-point keeps its map,
while a disturbance that keeps the error large is leaked against in proportion.
With a `deadzone` E a cycle whose |e(t)| < E teaches nothing: the error the rule uses is
e_E(t) = e(t) if |e(t)| >= E else 0, in the plain step and in rule (c)'s take-back (whose
amounts are the plain steps applied), while rule (c)'s sign-change test keeps the raw error
(a loop's own oscillation passes through the dead zone on every half-wave).

Rule (b)'s cubic drift term always pulls the drift z back towards zero. Rule (c) reads a sign
change of the error as an oscillation: the last T cycles' plain steps overshot, so they are
taken back, each at its own firing, at the larger rate eps_O (> eps), and the current error
teaches nothing. A cycle that was itself a sign change counts with its plain step too (the
formula is in errors and firings; skipping those cycles measured the same on the two-delay
plant). This is what damps a loop whose delay is longer than the learner credits
(docs/fuzzy.md has the reading of the paper's formula, whose signs and summation bounds were
lost, and the analysis).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from skilllang.fuzzy.controller import Active, Controller, Firing

RuleKind = Literal["a", "b", "c"]


@dataclass(frozen=True)
class LearningRule:
    """How a controller learns: which rule, its rate and the rate's schedule over practice.

    rate (eps) is in output units per input-error unit (m/N or rad/(N*m)). The rate halves
    every `halve_every` practice steps (counted from 0), never below `rate_min`. rate_osc is
    eps_O of rule (c) (default: 2 eps, "a bigger learning rate"); it follows the same schedule.
    window is T of rule (c), how many past cycles' plain steps a sign change takes back.
    gamma weighs rule (b)'s cubic drift term. bound (output units, or None) keeps every learned
    vertex within [-bound, bound] and on its written value's side of zero (`written_bounds`).
    leak (sigma, a fraction in (0, 1), or None) pulls each fired vertex that fraction of the
    way back to its written value per cycle, times its firing strength and the schedule's
    eps_t / eps; with leak_per (an error, or None) that fraction is reached at |e(t)| =
    leak_per and scales with |e(t)|. deadzone (E, error units, or None): no learning from
    |e(t)| < E.
    """

    kind: RuleKind = "a"
    rate: float = 0.01
    rate_min: float = 0.0
    halve_every: int | None = None
    gamma: float = 0.0
    rate_osc: float | None = None
    window: int = 2
    sign: float = +1.0
    bound: float | None = None
    leak: float | None = None
    deadzone: float | None = None
    leak_per: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("a", "b", "c"):
            raise ValueError(f"learning rule kind must be 'a', 'b' or 'c', got {self.kind!r}")
        if not (np.isfinite(self.rate) and self.rate >= 0.0):
            raise ValueError(f"learning rate must be finite and >= 0, got {self.rate}")
        if not (np.isfinite(self.rate_min) and self.rate_min >= 0.0):
            raise ValueError(f"minimum learning rate must be finite and >= 0, got {self.rate_min}")
        if self.halve_every is not None and self.halve_every < 1:
            raise ValueError(f"halve_every must be >= 1 practice step, got {self.halve_every}")
        if self.rate_osc is not None and not (np.isfinite(self.rate_osc) and self.rate_osc >= 0):
            raise ValueError(f"oscillation rate must be finite and >= 0, got {self.rate_osc}")
        if self.window < 0:
            raise ValueError(f"rule (c) window must be >= 0 cycles, got {self.window}")
        if not (np.isfinite(self.gamma) and self.gamma >= 0.0):
            raise ValueError(f"anti-drift gamma must be finite and >= 0, got {self.gamma}")
        if self.bound is not None and not (np.isfinite(self.bound) and self.bound > 0.0):
            raise ValueError(f"learning bound must be finite and > 0, got {self.bound}")
        if self.leak is not None and not (np.isfinite(self.leak) and 0.0 < self.leak < 1.0):
            raise ValueError(f"learning leak must be a fraction in (0, 1), got {self.leak}")
        if self.leak_per is not None and not (np.isfinite(self.leak_per) and self.leak_per > 0.0):
            raise ValueError(f"the leak's error must be finite and > 0, got {self.leak_per}")
        if self.leak_per is not None and self.leak is None:
            raise ValueError("a leak's error (leak_per) needs a leak")
        if self.deadzone is not None and not (np.isfinite(self.deadzone)
                                              and self.deadzone > 0.0):
            raise ValueError(f"learning dead zone must be finite and > 0, got {self.deadzone}")
        if self.sign not in (1.0, -1.0):
            raise ValueError(f"learning sign must be +1 or -1, got {self.sign}")

    def schedule_factor(self, practice_step: int) -> float:
        """Multiplier on the rate at a practice step: 0.5 ** (step // halve_every)."""
        if practice_step < 0:
            raise ValueError(f"practice step must be >= 0, got {practice_step}")
        if self.halve_every is None:
            return 1.0
        return 0.5 ** (practice_step // self.halve_every)

    def rate_at(self, practice_step: int) -> float:
        """eps at a practice step: halving schedule, never below rate_min."""
        return max(self.rate * self.schedule_factor(practice_step), self.rate_min)

    def rate_osc_at(self, practice_step: int) -> float:
        """eps_O of rule (c) at a practice step: eps_t times the written eps_O / eps, so that it
        keeps its ratio to eps on eps's floor too (eps_O > eps is what keeps rule (c) stable;
        floored at rate_min itself, the two became equal once eps reached its floor)."""
        base = 2.0 * self.rate if self.rate_osc is None else self.rate_osc
        if self.rate <= 0.0:
            return max(base * self.schedule_factor(practice_step), self.rate_min)
        return base * self.rate_at(practice_step) / self.rate

    def leak_at(self, practice_step: int) -> float:
        """sigma_t at a practice step: sigma * eps_t / eps (0 without a leak), so that the leak
        keeps its balance with the drive through the rate's schedule (sigma with eps 0)."""
        if self.leak is None:
            return 0.0
        if self.rate <= 0.0:
            return self.leak
        return min(self.leak * self.rate_at(practice_step) / self.rate, 1.0)


def written_bounds(written: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat per-vertex bounds (lo, hi) for a learned map: within [-bound, bound], and a vertex
    written positive stays >= 0, one written negative <= 0 (vertices written 0 take either).

    The magnitude is the author's largest correction a cycle, as an input is clipped to its
    universe: an error the loop did not cause (an outside vibration's, correlated from one
    cycle to the next) teaches rule (a)'s step a steeper map whatever the map already is, with
    nothing to stop it. The sign: a correction of the opposite sign pushes the force further
    from its set-point, which no error the loop itself caused can teach (the rule's sign
    right); rule (c) reading a vibration's sign changes as overshoot can.
    """
    w = np.asarray(written, dtype=float)
    lo = np.where(w > 0.0, 0.0, -bound).reshape(-1)
    hi = np.where(w < 0.0, 0.0, bound).reshape(-1)
    return lo, hi


class Learner:
    """Applies a LearningRule to one controller, cycle by cycle, within practice steps.

    A ring buffer holds the firings of the last `delay` inputs, so `update` at cycle t moves
    the vertices fired by x(t - delay); rule (c) keeps T more firings and the last T errors, so
    that a sign change can take back the last T updates. The controller's vertices are changed
    in place; the next evaluation uses them. With `rule.bound` the vertices are kept within
    `written_bounds(written, rule.bound)` after every move (`written`: the map the skill wrote, by
    default the controller's vertices now; a run going on from saved vertices passes the
    written ones). `rule.leak` pulls towards the same written map.
    """

    def __init__(self, controller: Controller, rule: LearningRule, delay: int = 1,
                 written: np.ndarray | None = None) -> None:
        if delay < 1:
            raise ValueError(f"learning delay must be >= 1 cycle, got {delay}")
        self.controller = controller
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self._written: np.ndarray | None = None  # flat, for the leak
        if rule.bound is not None or rule.leak is not None:
            w = controller.vertices if written is None else np.asarray(written, dtype=float)
            if w.shape != controller.shape:
                raise ValueError(f"written vertices of shape {w.shape}, controller "
                                 f"{controller.name!r} has {controller.shape}")
            if rule.bound is not None:
                self._bounds = written_bounds(w, rule.bound)
            if rule.leak is not None:
                self._written = w.reshape(-1).copy()
        self.rule = rule
        self.delay = int(delay)
        self._history = rule.window if rule.kind == "c" else 0  # firings kept for take-backs
        self._firings: deque[Firing | Active] = deque(maxlen=self.delay + self._history)
        # previous errors e(t-1)..e(t-T); at least one for the sign-change test
        self._errors: deque[float] = deque(maxlen=max(rule.window, 1))
        # the errors the take-back uses: the dead-zoned ones (the raw ones without a dead zone)
        self._taught: deque[float] = (deque(maxlen=max(rule.window, 1))
                                      if rule.deadzone is not None else self._errors)
        self._deadzone = rule.deadzone if rule.deadzone is not None else 0.0
        self.practice_step = 0
        self.rate = rule.rate_at(0)
        self.rate_osc = rule.rate_osc_at(0)
        self.leak = rule.leak_at(0)  # sigma_t of this practice step
        self.oscillations = 0  # cycles in this practice step where rule (c) saw a sign change
        self._plain = rule.kind == "a"

    @property
    def rate(self) -> float:
        """eps of this practice step."""
        return self._rate

    @rate.setter
    def rate(self, value: float) -> None:
        self._rate = float(value)
        self._gain = self.rule.sign * self._rate  # rule (a)'s step per unit error

    def begin_practice(self, step: int) -> None:
        """Start practice step `step` (from 0): pick the rates, clear the buffers."""
        self.practice_step = int(step)
        self.rate = self.rule.rate_at(step)
        self.rate_osc = self.rule.rate_osc_at(step)
        self.leak = self.rule.leak_at(step)
        self._firings.clear()
        self._errors.clear()
        self._taught.clear()
        self.oscillations = 0

    def step_size(self, error: float, drift: float = 0.0) -> float:
        """The scalar c with dd_i = c * N_i(x(t - delay)) for this cycle (before buffering):
        rule (c) on a sign change gives 0 (its take-back moves the older firings instead); an
        error within the dead zone teaches nothing (rule (b)'s drift term still acts)."""
        rule = self.rule
        taught = error if abs(error) >= self._deadzone else 0.0
        if rule.kind == "b":
            return rule.sign * self.rate * taught - self.rate * rule.gamma * drift ** 3
        if rule.kind == "c" and self.sign_change(error):
            return 0.0
        return rule.sign * self.rate * taught

    def sign_change(self, error: float) -> bool:
        """Rule (c)'s oscillation test e(t) * e(t-1) < 0 (false with no e(t-1) yet)."""
        return bool(self._errors) and error * self._errors[-1] < 0.0

    def update(self, x_now: Sequence[float], error: float, drift: float = 0.0,
               firing: Firing | None = None) -> float:
        """One cycle: move the vertices fired by x(t - delay) by the rule, then buffer x_now.

        Returns the scalar step c applied to x(t - delay)'s firing (dd_i = c * N_i); 0.0 while
        the buffer is filling and on a sign change of rule (c), whose take-back it applies.
        `firing` may pass controller.firing(x_now) when the caller already computed it.
        """
        buffered = self._firings
        e = float(error)
        taught = e if abs(e) >= self._deadzone else 0.0  # the dead zone's e_E(t)
        applied = 0.0
        if len(buffered) >= self.delay:
            if self._plain:  # rule (a), the common case, first
                applied = self._gain * taught
            elif self.rule.kind == "b":
                applied = self.step_size(e, float(drift))
            elif self.sign_change(e):  # rule (c): an oscillation
                self.oscillations += 1
                self._take_back()
            else:  # rule (c) while the error keeps its sign: rule (a)
                applied = self._gain * taught
            if applied != 0.0:
                # _move, inlined on the per-cycle path; (a) and (b) keep just `delay` firings
                old = buffered[0] if self._history == 0 else buffered[-self.delay]
                if isinstance(old, Firing):
                    # indices within one firing are distinct, so a fancy-index add is exact
                    self.controller.flat_vertices[old.index] += applied * old.weight
                else:  # an Active block: its weights are built only now, scaled on the way
                    self.controller.add_to_block(old, applied)
            if self._written is not None and self.leak > 0.0:
                self._leak(buffered[0] if self._history == 0 else buffered[-self.delay], e)
            if self._bounds is not None:
                self._clip()
        self._errors.append(e)
        if self._taught is not self._errors:
            self._taught.append(taught)
        # the cheap Active (memoised by the evaluation of x_now) stands in for its Firing
        buffered.append(firing if firing is not None else self.controller.active(x_now))
        return applied

    def _take_back(self) -> None:
        """Rule (c) on a sign change: -sign * eps_O * e(t - tau) * N_i(x(t - tau - delay)) for
        tau = 1..T, as far as this practice step's buffers reach back."""
        buffered, errors = self._firings, self._taught
        gain = -self.rule.sign * self.rate_osc
        for tau in range(1, min(self.rule.window, len(errors)) + 1):
            back = self.delay + tau
            if back > len(buffered):
                break
            if errors[-tau] != 0.0:
                self._move(buffered[-back], gain * errors[-tau])

    def _leak(self, fired: Firing | Active, error: float) -> None:
        """d_i += -s * N_i * (d_i - w_i) over x(t - delay)'s firing, s = sigma_t, or with
        `leak_per` E, s = min(sigma_t * |e(t)| / E, 1) (s * N_i <= 1, so no vertex is pulled
        past its written value)."""
        per = self.rule.leak_per
        s = self.leak if per is None else min(self.leak * abs(error) / per, 1.0)
        if isinstance(fired, Firing):
            index, weight = fired.index, fired.weight
        else:
            c = self.controller
            index, weight = c.block_offsets + fired.base, c.weights_of(fired)
        flat = self.controller.flat_vertices
        flat[index] -= (s * weight) * (flat[index] - self._written[index])  # type: ignore[index]

    def _clip(self) -> None:
        """Keep every vertex within its bounds (rule.bound, the written signs), in place."""
        lo, hi = self._bounds  # type: ignore[misc]
        flat = self.controller.flat_vertices
        np.clip(flat, lo, hi, out=flat)

    def _move(self, fired: Firing | Active, step: float) -> None:
        """d_i += step * N_i over one buffered firing."""
        if isinstance(fired, Firing):
            # indices within one firing are distinct, so a fancy-index add is exact
            self.controller.flat_vertices[fired.index] += step * fired.weight
        else:  # an Active block: its weights are built only now, scaled on the way
            self.controller.add_to_block(fired, step)

    def pending(self) -> list[Firing]:
        """The firings of the last `delay` inputs, oldest first: the next update moves the
        first one's vertices (rule (c)'s take-back reaches the T older ones it keeps too)."""
        c = self.controller
        recent = list(self._firings)[-self.delay:]
        return [f if isinstance(f, Firing) else Firing(c.block_offsets + f.base, c.weights_of(f))
                for f in recent]
