"""Baselines for `skilllang compare`: a PID force loop per controller slot, tuned automatically.

Tuning procedure (documented in docs/running.md): the PID of every controller slot starts from
kp = the slot's learning rate (its natural m/N per cycle scale; 2e-5 m/N or 2e-3 rad/(N*m)
without one), ki = kp / 20 and kd = kp / 2, times three multipliers shared by every slot that
start at 1, 1 and 0 (kd off). A coordinate search then tries doubling and halving each of the
three multipliers (kp, ki, kd; kd, while off, at 0.5 and 0.125), moving to the first neighbour
that lowers the trial cost, until none does or the budget of trials (the first one included)
is spent. One trial is one run of the main task on the same scenario and seed; its cost
is the mean-squared force error of the headline arms, plus a large penalty when the run fails
(smaller the longer it survived). Nothing is cached between invocations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from skilllang.cell.api import Cell, Scenario
from skilllang.compile.program import Program
from skilllang.runtime.interpreter import RunOptions, run_program
from skilllang.runtime.laws import PidGains, pid_laws
from skilllang.runtime.summary import RunResult

FAIL_PENALTY = 1.0e3  # N^2: any failed trial costs more than any successful one


@dataclass(frozen=True)
class Tuning:
    gains: dict[str, PidGains]
    trials: int
    cost: float  # the best trial's
    history: list[tuple[tuple[float, float, float], float]]  # (kp, ki, kd multipliers), cost

    @property
    def all_failed(self) -> bool:
        """Whether every trial failed: then the best cost is mostly the failure penalty."""
        return bool(self.history) and self.cost >= FAIL_PENALTY


def initial_gains(program: Program) -> dict[str, PidGains]:
    """Starting gains per controller slot, from the scale of its learning rate."""
    out = {}
    for name, spec in program.controllers.items():
        if spec.learning is not None:
            kp = spec.learning.rate
        else:
            kp = 2e-3 if spec.output.motion == "rotate" else 2e-5
        out[name] = PidGains(kp=kp, ki=kp / 20.0, kd=0.0)
    return out


def trial_cost(result: RunResult) -> float:
    """Mean-squared force error of the run, plus the failure penalty."""
    if not result.practice:
        return 2 * FAIL_PENALTY
    p = result.practice[-1]
    mse = sum(p.pooled().mse().values())
    if result.success:
        return mse
    return FAIL_PENALTY * (1.0 + 1.0 / (1.0 + p.sim_time_s)) + mse


def tune_pid(
    program: Program,
    cell: Cell,
    scenario: Scenario,
    seed: int,
    budget: int = 8,
    on_trial: Callable[[int, float], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
) -> Tuning:
    """Coordinate search over the (kp, ki, kd) multipliers within `budget` trials; a trial
    interrupted (`stop_requested`) raises RunInterrupted."""
    # kd's multiplier starts at 0 (off); when switched on, kd is a share of kp
    base = {n: replace(g, kd=g.kp * 0.5) for n, g in initial_gains(program).items()}
    if not base:  # no controller slot: every trial would run the same task, nothing to tune
        return Tuning({}, 0, 0.0, [])
    opts = RunOptions(practice=1, seed=seed, learn=False, stop_requested=stop_requested)

    def cost(m: tuple[float, float, float]) -> float:
        gains = {n: PidGains(g.kp * m[0], g.ki * m[1], g.kd * m[2]) for n, g in base.items()}
        one_task = replace(program, curriculum=())
        res = run_program(one_task, cell, scenario, opts, pid_laws(one_task, gains),
                          controller_kind="pid")
        c = trial_cost(res)
        if on_trial is not None:
            on_trial(len(history) + 1, c)
        history.append((m, c))
        return c

    history: list[tuple[tuple[float, float, float], float]] = []
    tried: dict[tuple[float, float, float], float] = {}
    best = (1.0, 1.0, 0.0)
    best_cost = tried[best] = cost(best)
    while len(history) < budget:
        neighbours = []
        for axis in range(3):
            for factor in (2.0, 0.5):
                m = list(best)
                m[axis] = m[axis] * factor if m[axis] else 0.25 * factor  # kd starts off
                cand = (m[0], m[1], m[2])
                if cand not in tried:
                    neighbours.append(cand)
        if not neighbours:
            break
        improved = False
        for cand in neighbours:
            if len(history) >= budget:
                break
            c = tried[cand] = cost(cand)
            if c < best_cost:
                best, best_cost, improved = cand, c, True
                break
        if not improved:
            break  # a local minimum of the multipliers on this grid
    gains = {n: PidGains(g.kp * best[0], g.ki * best[1], g.kd * best[2]) for n, g in base.items()}
    return Tuning(gains, len(history), best_cost, history)
