"""The practice plan: which task each practice step runs and which controllers learn in it."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from skilllang.compile.program import Program


@dataclass(frozen=True)
class PlannedStep:
    index: int  # practice-step index, 0-based
    stage: str  # curriculum stage name, or "main" for the main task
    task: str
    learn: tuple[str, ...]  # controllers whose vertices are updated in this step
    stage_index: int = -1  # position of its stage in the curriculum; -1 for the main task
    settle: bool = False  # its stage repeats `until settled`


# A stage that repeats `until settled` ends once a step's mean-squared force error fell by less
# than this fraction of the step's before it, or rose (method.md section 4: practice steps
# repeat until the mean-squared force error stops falling).
SETTLED_FALL = 0.05


def learnable(program: Program) -> tuple[str, ...]:
    """Controllers that have a learning clause, in the order of the program."""
    return tuple(n for n, s in program.controllers.items() if s.learning is not None)


def learning_error(program: Program, learn: Sequence[str], mse: Mapping[str, float]) -> float:
    """A step's mean-squared force error along what the controllers `learn` correct: the sum
    of `mse` ("arm.axis" -> N^2, as the recording's learning curve has it) over their
    translations' arm and axis; over all of `mse` if none of them translates (a rotation's
    error is a torque)."""
    keys = {f"{o.arm}.{o.axis}" for n in learn if (spec := program.controllers.get(n))
            is not None and (o := spec.output).motion == "translate"}
    return float(sum(v for k, v in mse.items() if k in keys or not keys))


def settled(errors: Sequence[float]) -> bool:
    """Whether the last of a stage's steps' mean-squared force errors fell by less than
    SETTLED_FALL of the one before it (two steps at least)."""
    return len(errors) >= 2 and errors[-1] > (1.0 - SETTLED_FALL) * errors[-2]


def next_step(program: Program, practice: int | None,
              done: Sequence[tuple[PlannedStep, Mapping[str, float] | None]]
              ) -> PlannedStep | None:
    """The practice step after the steps `done` (each with its mean-squared force error per
    "arm.axis", or None where it is not known yet: such a step settles no stage), or None
    when the run is complete.

    The curriculum runs first, each stage `repeat` times (one that repeats `until settled`
    fewer once it has), then the main task once with every learnable controller learning: that
    is the default. With `practice` = N, the first N steps of that sequence run; steps beyond it
    repeat the main task with every learnable controller learning.
    """
    if practice is not None and practice < 1:
        raise ValueError(f"--practice must be at least 1, got {practice}")
    n = len(done)
    if practice is not None and n >= practice:
        return None
    i = 0
    for k, stage in enumerate(program.curriculum):
        errors: list[float | None] = []
        while i < n and done[i][0].stage_index == k:
            mse = done[i][1]
            errors.append(None if mse is None else learning_error(program, stage.learn, mse))
            i += 1
        known = [e for e in errors[-2:] if e is not None]
        if len(errors) < max(1, stage.repeat) and not (
                stage.settle and len(known) == 2 and settled(known)):
            return PlannedStep(n, stage.name, stage.task, tuple(stage.learn), k, stage.settle)
    if practice is None and n > i:  # the main task has run once
        return None
    return PlannedStep(n, "main", program.main_task, learnable(program))


def practice_goal(program: Program, practice: int | None,
                  history: Sequence[tuple[PlannedStep, Mapping[str, float] | None]]
                  ) -> int | None:
    """The `practice` argument of `next_step` for a run that takes `practice` steps after the
    steps of `history` (a loaded run's, saved by an earlier one; none for a fresh run): N more
    steps; without N, what is left of the default plan, or the main task once more if the
    saved run had finished it (as `--practice` one longer would have run it)."""
    n = len(history)
    if practice is not None and practice < 1:
        raise ValueError(f"--practice must be at least 1, got {practice}")
    if practice is not None:
        return n + practice
    if n and next_step(program, None, history) is None:
        return n + 1
    return None


def practice_plan(program: Program, practice: int | None,
                  history: Sequence[tuple[PlannedStep, Mapping[str, float]]] = ()
                  ) -> list[PlannedStep]:
    """The longest plan for `practice` steps after `history` (None: the default), as
    `next_step` gives it when no stage settles early after the history: the progress
    display's total. It starts with the history's own steps."""
    goal = practice_goal(program, practice, history)
    done: list[tuple[PlannedStep, Mapping[str, float] | None]] = list(history)
    while (step := next_step(program, goal, done)) is not None:
        done.append((step, None))
    return [p for p, _ in done]


def experience(plan: list[PlannedStep], upto: int, controller: str) -> int:
    """How many steps before `upto` taught `controller`: the index its rate schedule uses."""
    return sum(1 for s in plan[:upto] if controller in s.learn)


# -- a saved run's progress -----------------------------------------------------------------
# A vertex file records the practice steps its run completed, so that `run --load` continues
# the plan and the rate schedules where that run stopped. Each step keeps its stage (by name
# and position, checked against the plan again on load), the controllers it taught (whose
# count is each controller's rate-schedule index, `experience`) and its mean-squared force
# error per "arm.axis" (what decides whether an `until settled` stage has settled).

History = list[tuple[PlannedStep, dict[str, float]]]


class ProgressError(ValueError):
    """A saved progress record that does not fit the skill's practice plan (hand-edited)."""


def progress_record(program: Program, done: Sequence[tuple[PlannedStep, Mapping[str, float]]]
                    ) -> dict[str, object]:
    """The JSON object a vertex file keeps of the steps `done` (a loaded run's history first)."""
    ran = [p for p, _ in done]
    return {
        "steps": len(done),
        # redundant with `plan`, kept for a reader: each controller's rate-schedule index
        "experience": {n: experience(ran, len(ran), n) for n in program.controllers},
        "plan": [{"stage": p.stage, "stage_index": p.stage_index, "task": p.task,
                  "learn": list(p.learn), "mse_force_n2": dict(mse)} for p, mse in done],
    }


def _mse_of(entry: object, k: int) -> dict[str, float]:
    if not isinstance(entry, dict) or not all(isinstance(key, str) for key in entry):
        raise ProgressError(f"step {k}'s mse_force_n2 is not an object of numbers")
    out: dict[str, float] = {}
    for key, value in entry.items():
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value) or value < 0):
            raise ProgressError(f"step {k}'s mse_force_n2[{key!r}] is {value!r}, not a "
                                "finite number >= 0")
        out[key] = float(value)
    return out


def restore_history(program: Program, record: object) -> History:
    """The steps a progress record holds, as `next_step` plans them, checked against the
    program: each step must be the one the plan gives after the steps before it (so a stage
    that settled in the saved run has settled here too). ProgressError names what is wrong."""
    if not isinstance(record, dict):
        raise ProgressError("it is not an object")
    plan, steps = record.get("plan"), record.get("steps")
    if not isinstance(plan, list):
        raise ProgressError("'plan' is not a list")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps != len(plan):
        raise ProgressError(f"'steps' is {steps!r}, but 'plan' has {len(plan)}")
    done: History = []
    for k, entry in enumerate(plan):
        if not isinstance(entry, dict):
            raise ProgressError(f"step {k} is not an object")
        expected = next_step(program, len(plan), done)
        assert expected is not None  # fewer than len(plan) steps are done
        saved = (entry.get("stage"), entry.get("stage_index"), entry.get("learn"),
                 entry.get("task"))
        if saved != (expected.stage, expected.stage_index, list(expected.learn), expected.task):
            raise ProgressError(f"step {k} is {saved[0]!r} (stage {saved[1]!r}, task "
                                f"{saved[3]!r}, learning {saved[2]!r}), but the skill's plan "
                                f"has {expected.stage!r} there (stage {expected.stage_index}, "
                                f"task {expected.task!r}, learning {list(expected.learn)})")
        done.append((expected, _mse_of(entry.get("mse_force_n2"), k)))
    counts = record.get("experience")
    ran = [p for p, _ in done]
    want = {n: experience(ran, len(ran), n) for n in program.controllers}
    if counts != want:
        raise ProgressError(f"'experience' is {counts!r}, but the plan's steps give {want}")
    return done
