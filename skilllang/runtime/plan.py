"""The practice plan: which task each practice step runs and which controllers learn in it."""

from __future__ import annotations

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
              done: Sequence[tuple[PlannedStep, Mapping[str, float]]],
              settling: bool = True) -> PlannedStep | None:
    """The practice step after the steps `done` (each with its mean-squared force error per
    "arm.axis"), or None when the run is complete; with `settling` False, as if no stage
    ever settled.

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
        errors = []
        while i < n and done[i][0].stage_index == k:
            errors.append(learning_error(program, stage.learn, done[i][1]))
            i += 1
        if len(errors) < max(1, stage.repeat) and not (
                settling and stage.settle and settled(errors)):
            return PlannedStep(n, stage.name, stage.task, tuple(stage.learn), k, stage.settle)
    if practice is None and n > i:  # the main task has run once
        return None
    return PlannedStep(n, "main", program.main_task, learnable(program))


def practice_plan(program: Program, practice: int | None) -> list[PlannedStep]:
    """The longest plan for `practice` steps (None: the default), as `next_step` gives it
    when no stage settles early: the progress display's total."""
    steps: list[PlannedStep] = []
    while (step := next_step(program, practice, [(p, {}) for p in steps],
                             settling=False)) is not None:
        steps.append(step)
    return steps


def experience(plan: list[PlannedStep], upto: int, controller: str) -> int:
    """How many steps before `upto` taught `controller`: the index its rate schedule uses."""
    return sum(1 for s in plan[:upto] if controller in s.learn)
