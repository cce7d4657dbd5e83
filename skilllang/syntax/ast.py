"""The typed syntax tree of a .skill file: what the user wrote, with source spans, before checks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeVar

# The words of a rule (`IF E IS Neg AND D IS Far THEN M Back`), matched in any case: no term or
# singleton may be named like one, since a rule naming it would be read wrongly.
RULE_KEYWORDS = frozenset({"IF", "AND", "THEN", "IS"})


@dataclass(frozen=True)
class Span:
    """A 1-based source position (start line and column, end line and column)."""

    line: int
    column: int
    end_line: int
    end_column: int


@dataclass(frozen=True)
class Ident:
    text: str
    span: Span


@dataclass(frozen=True)
class Quantity:
    """A number with its unit as written (`-1.5 N`); `unit` is None when none was written."""

    value: float
    text: str  # the number as written, kept so that fmt reproduces it exactly
    unit: str | None
    span: Span
    unit_span: Span | None = None  # where the unit is written (a unit error points at it)


@dataclass(frozen=True)
class Count:
    """A plain number where a count is expected (order, granularity, window, repeat)."""

    value: float
    text: str
    span: Span


@dataclass(frozen=True)
class Signal:
    """A sensor signal of an arm, e.g. `force_error(bolt_hand, z)`, `distance(nut_hand)`, `time`."""

    name: Ident
    args: tuple[Ident, ...]
    span: Span


# ---- inputs and outputs ----------------------------------------------------------------------


@dataclass(frozen=True)
class Order:
    value: Count
    span: Span


@dataclass(frozen=True)
class Granularity:
    value: Count
    span: Span


@dataclass(frozen=True)
class Knots:
    values: tuple[Quantity, ...]
    span: Span


@dataclass(frozen=True)
class Terms:
    names: tuple[Ident, ...]
    span: Span


InputOption = Order | Granularity | Knots | Terms


@dataclass(frozen=True)
class InputDecl:
    name: Ident
    signal: Signal
    lo: Quantity
    hi: Quantity
    options: tuple[InputOption, ...]
    span: Span


@dataclass(frozen=True)
class Motion:
    """What an output drives: `translate(arm, axis)` or `rotate(arm)`."""

    kind: Ident
    args: tuple[Ident, ...]
    span: Span


@dataclass(frozen=True)
class Singleton:
    name: Ident
    value: Quantity | None  # None: written `?`, unknown, starts at zero
    span: Span


@dataclass(frozen=True)
class OutputDecl:
    name: Ident
    motion: Motion
    unit: Ident
    singletons: tuple[Singleton, ...]
    span: Span


# ---- controllers -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Condition:
    input: Ident
    term: Ident  # a core term's name, or a virtual term's as `show` prints it (`<lo>`)
    span: Span

    @property
    def virtual(self) -> bool:
        """Whether the term is a virtual end term (`<lo>`, `<hi2>`): it names marginal vertices."""
        return self.term.text.startswith("<")


@dataclass(frozen=True)
class Rule:
    conditions: tuple[Condition, ...]
    output: Ident
    singleton: Ident
    span: Span


LearnKey = Literal["rate", "halve_every", "min", "gamma", "oscillation", "window", "sign",
                   "bound", "leak", "leak_per", "deadzone"]


@dataclass(frozen=True)
class LearnOption:
    key: LearnKey
    value: Quantity | Count | str  # str only for `sign` ("+" or "-")
    span: Span


@dataclass(frozen=True)
class LearnClause:
    kind: Ident  # a, b or c
    options: tuple[LearnOption, ...]
    span: Span


@dataclass(frozen=True)
class ControllerDecl:
    name: Ident
    output: Ident
    inputs: tuple[Ident, ...]
    rules: tuple[Rule, ...]
    learn: LearnClause | None
    span: Span


# ---- guards ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Threshold:
    signal: Signal
    op: str
    value: Quantity
    absolute: bool  # written |signal|
    span: Span
    held: Quantity | None = None  # `for 0.1 s`: the condition must hold this long


@dataclass(frozen=True)
class Impulse:
    signal: Signal
    op: str
    value: Quantity
    window: Quantity
    absolute: bool
    span: Span


@dataclass(frozen=True)
class Mean:
    """`mean SIGNAL OP VALUE within W`: the signal's mean over the last W compared."""

    signal: Signal
    op: str
    value: Quantity
    window: Quantity
    absolute: bool  # written |signal|: the size of the mean
    span: Span


@dataclass(frozen=True)
class Timeout:
    duration: Quantity
    span: Span


@dataclass(frozen=True)
class AllOf:
    """`cond and cond ...`: fires in a cycle in which every part holds."""

    conds: tuple[Threshold | Impulse | Timeout, ...]
    span: Span


Cond = Threshold | Impulse | Mean | Timeout | AllOf


@dataclass(frozen=True)
class Guard:
    outcome: Literal["done", "fail"]
    cond: Cond
    label: Ident | None
    span: Span


# ---- phases and tasks ------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """A one-quantity phase setting: `speed 5 mm/s`, `radius 3 mm`, `pitch 0.5 mm`, `for 2 s`."""

    key: Literal["speed", "radius", "pitch", "for"]
    value: Quantity
    span: Span


@dataclass(frozen=True)
class Desired:
    """`force z = -3 N` or `torque z = 0 N*m`: the set-point of the phase along a sensor axis."""

    kind: Literal["force", "torque"]
    axis: Ident
    value: Quantity
    span: Span


@dataclass(frozen=True)
class Using:
    controllers: tuple[Ident, ...]
    span: Span


@dataclass(frozen=True)
class Offset:
    axis: Ident | None  # None for `rotate ... by 90 deg`
    value: Quantity
    span: Span


@dataclass(frozen=True)
class By:
    offsets: tuple[Offset, ...]
    span: Span


@dataclass(frozen=True)
class Regrasp:
    margin: Quantity
    back: Quantity | None
    span: Span


@dataclass(frozen=True)
class Frame:
    name: Ident
    span: Span


PhaseOption = Setting | Desired | Using | By | Regrasp | Frame


@dataclass(frozen=True)
class PhaseDecl:
    kind: Ident
    arm: Ident | None
    options: tuple[PhaseOption, ...]
    guards: tuple[Guard, ...]
    span: Span


@dataclass(frozen=True)
class Terminate:
    cond: Cond
    label: Ident | None
    span: Span


@dataclass(frozen=True)
class DoStep:
    """`do NAME`: the phases of the sequence NAME, written out at this place."""

    name: Ident
    span: Span


Step = PhaseDecl | Terminate | DoStep


@dataclass(frozen=True)
class TaskDecl:
    name: Ident
    steps: tuple[Step, ...]
    span: Span


@dataclass(frozen=True)
class SequenceDecl:
    """`sequence NAME` and its steps: what tasks and other sequences `do`."""

    name: Ident
    steps: tuple[Step, ...]  # a Terminate here is parsed, and refused by the compiler
    span: Span


# ---- curriculum and header -------------------------------------------------------------------


@dataclass(frozen=True)
class StageDecl:
    name: Ident
    task: Ident
    learn: tuple[Ident, ...]
    repeat: Count | None
    span: Span
    settle: Span | None = None  # `until settled` after the repeat count, where it is written


@dataclass(frozen=True)
class CurriculumDecl:
    stages: tuple[StageDecl, ...]
    span: Span


@dataclass(frozen=True)
class NameDecl:
    """`skill NAME`, `scenario NAME` or `main NAME`."""

    keyword: Literal["skill", "scenario", "main"]
    name: Ident
    span: Span


Item = (NameDecl | InputDecl | OutputDecl | ControllerDecl | TaskDecl | SequenceDecl
        | CurriculumDecl)


@dataclass(frozen=True)
class Comment:
    text: str  # including the leading '#'
    line: int
    column: int


ItemT = TypeVar("ItemT")


@dataclass(frozen=True)
class SkillFile:
    path: str
    source: str
    items: tuple[Item, ...]
    comments: tuple[Comment, ...]

    def of(self, kind: type[ItemT]) -> list[ItemT]:
        """The items of one kind (`InputDecl`, `TaskDecl`, ...), in the order of the file."""
        return [it for it in self.items if isinstance(it, kind)]
