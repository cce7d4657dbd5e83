"""The practice plan: which task each practice step runs and which controllers learn in it."""

from __future__ import annotations

from dataclasses import dataclass

from skilllang.compile.program import Program


@dataclass(frozen=True)
class PlannedStep:
    index: int  # practice-step index, 0-based
    stage: str  # curriculum stage name, or "main" for the main task
    task: str
    learn: tuple[str, ...]  # controllers whose vertices are updated in this step


def learnable(program: Program) -> tuple[str, ...]:
    """Controllers that have a learning clause, in the order of the program."""
    return tuple(n for n, s in program.controllers.items() if s.learning is not None)


def curriculum_steps(program: Program) -> list[tuple[str, str, tuple[str, ...]]]:
    """The curriculum expanded by its repeat counts: (stage, task, learn) per practice step."""
    out: list[tuple[str, str, tuple[str, ...]]] = []
    for stage in program.curriculum:
        out.extend([(stage.name, stage.task, tuple(stage.learn))] * max(1, stage.repeat))
    return out


def practice_plan(program: Program, practice: int | None) -> list[PlannedStep]:
    """The plan for `practice` steps (None: the default).

    The curriculum runs first, then the main task once with every learnable controller
    learning: that is the default. With `practice` = N, the first N steps of that sequence run;
    steps beyond it repeat the main task with every learnable controller learning.
    """
    if practice is not None and practice < 1:
        raise ValueError(f"--practice must be at least 1, got {practice}")
    base = curriculum_steps(program) + [("main", program.main_task, learnable(program))]
    n = len(base) if practice is None else practice
    steps = [PlannedStep(i, *base[i]) for i in range(min(n, len(base)))]
    for i in range(len(steps), n):
        steps.append(PlannedStep(i, "main", program.main_task, learnable(program)))
    return steps


def experience(plan: list[PlannedStep], upto: int, controller: str) -> int:
    """How many steps before `upto` taught `controller`: the index its rate schedule uses."""
    return sum(1 for s in plan[:upto] if controller in s.learn)
