"""skilllang.runtime: the interpreter of compiled tasks and practice steps against a Cell."""

from skilllang.runtime.interpreter import (
    Progress,
    RecorderLike,
    RunAborted,
    RunInterrupted,
    RunOptions,
    describe_guard,
    run_program,
)
from skilllang.runtime.laws import (
    ControlLaw,
    FuzzyLaw,
    PidGains,
    PidLaw,
    fuzzy_laws,
    learned_vertices,
    pid_laws,
)
from skilllang.runtime.plan import PlannedStep, practice_plan
from skilllang.runtime.summary import (
    ForceStats,
    PracticeResult,
    RunResult,
    step_summaries,
    summary_table,
)

__all__ = [
    "ControlLaw",
    "ForceStats",
    "FuzzyLaw",
    "PidGains",
    "PidLaw",
    "PlannedStep",
    "PracticeResult",
    "Progress",
    "RecorderLike",
    "RunAborted",
    "RunInterrupted",
    "RunOptions",
    "RunResult",
    "describe_guard",
    "fuzzy_laws",
    "learned_vertices",
    "pid_laws",
    "practice_plan",
    "run_program",
    "step_summaries",
    "summary_table",
]
