"""The compiled program: plain data the compiler hands to the runtime (all quantities in SI).

This module is the contract between `skilllang.compile` and `skilllang.runtime`. Everything in
it is a frozen dataclass of numbers, strings and `skilllang.fuzzy` objects (and the program's
warnings, `skilllang.syntax.diagnostics`); nothing here knows the syntax tree or the simulator.
Units are SI throughout: m, rad, N, N*m, s, m/s, rad/s. A controller output is a correction per
control cycle (m or rad); learning rates are in m/N (translation) or rad/(N*m) (rotation). The
source units are kept only for display and export.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from skilllang.fuzzy import Controller, LearningRule
from skilllang.syntax.diagnostics import Diagnostics

ARMS: tuple[str, ...] = ("bolt_hand", "nut_hand")
AXES: tuple[str, ...] = ("x", "y", "z")  # sensor axes X, Y, Z = tool N, O, A


@dataclass(frozen=True)
class SourceSpan:
    """Where a construct came from, for messages at run time (1-based line and column)."""

    path: str
    line: int
    column: int

    def where(self) -> str:
        """`path:line:col`, as the compiler's diagnostics write a position."""
        return f"{self.path}:{self.line}:{self.column}"


# What an input variable or a guard reads. `axis` is None for scalar signals.
SignalKind = Literal[
    "force",  # measured force along a sensor axis, N (filtered, tared)
    "torque",  # measured torque about a sensor axis, N*m
    "force_error",  # force - desired force of the current phase along that axis, N
    "torque_error",  # torque - desired torque of the current phase, N*m
    "distance",  # shoulder-wrist distance of the arm, m (seed 000's proxy for inertia)
    "drift",  # accumulated correction: commanded pose - nominal trajectory, along a tool axis, m
    "wrist_angle",  # last joint angle, rad
    "time",  # time in the current phase, s
    "travel",  # distance travelled by the arm's tool in the current phase, m
    "rotation",  # angle turned about the approach axis in the current phase, rad
]


@dataclass(frozen=True)
class SignalRef:
    kind: SignalKind
    arm: str | None = None  # None only for "time"
    axis: str | None = None  # "x" | "y" | "z" for force/torque/errors/drift; None otherwise

    def label(self) -> str:
        """A stable name used in progress output and recordings, e.g. `force_error.bolt_hand.z`."""
        return ".".join(p for p in (self.kind, self.arm, self.axis) if p)

    def written(self) -> str:
        """The signal as the language writes it, e.g. `force_error(bolt_hand, z)`."""
        args = ", ".join(p for p in (self.arm, self.axis) if p)
        return f"{self.kind}({args})" if args else self.kind


@dataclass(frozen=True)
class InputVar:
    name: str
    signal: SignalRef
    terms: tuple[str, ...]  # core terms, bound in order to the core basis functions
    unit: str  # source unit, for display


@dataclass(frozen=True)
class OutputVar:
    name: str
    arm: str
    motion: Literal["translate", "rotate"]  # translate along tool `axis`; rotate about approach (z)
    axis: str
    singletons: dict[str, float | None]  # name -> value in SI per cycle, None = unknown (starts 0)
    unit: str  # source unit ("mm" or "deg"), for display and export


@dataclass(frozen=True)
class ControllerSpec:
    """A named rule base compiled to a B-spline controller, and how it learns."""

    name: str
    inputs: tuple[InputVar, ...]
    output: OutputVar
    controller: Controller  # the engine object; its vertices are the initial ones
    core_rules: frozenset[tuple[int, ...]]  # core basis-index tuples written by the user
    learning: LearningRule | None
    span: SourceSpan
    # basis-index tuple -> singleton name the user's rule gives it (for show/export); additive
    rule_singletons: dict[tuple[int, ...], str] = field(default_factory=dict)
    # marginal basis-index tuples a rule names with a virtual term (`IF E IS <lo> ...`); a
    # field of its own, left out of the digest while empty, so older skills keep their hash
    marginal_rules: frozenset[tuple[int, ...]] = frozenset()

    @property
    def written(self) -> frozenset[tuple[int, ...]]:
        """Every basis-index tuple a rule sets, core and marginal."""
        return self.core_rules | self.marginal_rules


GuardKind = Literal["threshold", "impulse", "mean", "timeout"]
Comparison = Literal["<", "<=", ">", ">=", "abs>", "abs<"]


@dataclass(frozen=True)
class Guard:
    """A condition that ends a phase (outcome "done") or the run (outcome "fail").

    threshold: signal `op` value, in every cycle of the last `window` s if window > 0 (a
    sustained condition: a spike shorter than that does not fire it).  impulse: |signal(t) -
    signal(t - window)| > value (or the signed jump with op ">" / "<").  mean: the signal's mean
    over the cycles of the last `window` s `op` value (|mean| with "abs>" / "abs<"), once the
    window is full.  timeout: phase time >= value (signal is None).  `also`: further
    conditions (`... and ...`), each watched with its own window; the guard fires in a cycle
    in which this one and all of them hold.
    """

    kind: GuardKind
    signal: SignalRef | None
    op: Comparison
    value: float
    window: float = 0.0  # s: the impulse's or mean's window, or how long a threshold must hold
    outcome: Literal["done", "fail"] = "done"
    label: str = ""  # event name shown in the recording: "contact", "hole_found", "notch", ...
    span: SourceSpan | None = None
    also: tuple[Guard, ...] = ()

    def parts(self) -> tuple[Guard, ...]:
        """This condition and its `and` parts, in the order written."""
        return (self, *self.also)


PhaseKind = Literal[
    "approach",  # move along tool +z (approach) at `speed` until a guard (contact)
    "spiral_search",  # Archimedean spiral in tool x/y holding the desired force
    "notch_find",  # rotate counterclockwise about approach until the axial impulse
    "screw_in",  # hold forward force, rotate clockwise, regrasp at the wrist limit
    "move",  # straight tool-frame translation by `offset` at `speed`
    "rotate",  # rotation about approach by `angle` at `angular_speed`
    "hold",  # keep position (controllers still active) until a guard or `duration`
    "open",  # open the gripper(s)
    "close",  # close the gripper(s)
    "wait",  # do nothing for `duration`
]
# In free flight (approach) the force error is not the consequence of the last correction,
# which every learning rule assumes: controllers act there but don't learn.
NON_LEARNING_PHASES: frozenset[str] = frozenset({"approach"})


@dataclass(frozen=True)
class Via:
    """A `do` a phase was inlined through: the sequence it names and where it is written."""

    sequence: str
    span: SourceSpan


@dataclass(frozen=True)
class Phase:
    kind: PhaseKind
    name: str
    arms: tuple[str, ...]  # which arms move in this phase
    controllers: tuple[str, ...]  # names of the controllers active in this phase
    desired_force: dict[tuple[str, str], float]  # (arm, axis) -> N, tool frame; absent = 0
    desired_torque: dict[tuple[str, str], float]  # (arm, axis) -> N*m
    # Motion parameters in SI; which keys exist depends on `kind`:
    #   approach: speed (m/s)          spiral_search: radius, pitch (m), speed (m/s)
    #   notch_find / screw_in / rotate: angular_speed (rad/s); rotate: angle (rad)
    #   screw_in: regrasp_margin (rad before the wrist limit), regrasp_back (rad, optional)
    #   move: offset_x, offset_y, offset_z (m, tool frame), speed (m/s); frame "tool"|"world"
    #   hold / wait: duration (s, optional)
    params: dict[str, float]
    guards: tuple[Guard, ...]
    frame: Literal["tool", "world"] = "tool"
    span: SourceSpan | None = None  # where it is written: in its sequence if inlined
    # the `do`s that inlined it, outermost first (empty: written in the task); provenance for
    # `show` and messages, left out of the digest, so inlining keeps the hash of writing out
    via: tuple[Via, ...] = ()


def describe_phase(phase: Phase) -> str:
    """The phase as every run-time message names it: its name, kind and where it is written,
    then the chain of `do`s that inlined it, innermost first (the way to read back to the
    task), e.g. `phase 'approach' (approach at s.skill:12:5 in sequence find_hole, done by
    `do find_hole` at s.skill:30:5)`. Phase names are generated over the inlined task, so
    without the position a reader cannot tell which line ran. Without a span (a phase built
    in code): `phase 'approach' (approach)`."""
    if phase.span is None:
        return f"phase {phase.name!r} ({phase.kind})"
    parts = [f"{phase.kind} at {phase.span.where()}"]
    for via in reversed(phase.via):
        parts[-1] += f" in sequence {via.sequence}"
        parts.append(f"done by `do {via.sequence}` at {via.span.where()}")
    return f"phase {phase.name!r} ({', '.join(parts)})"


@dataclass(frozen=True)
class Task:
    name: str
    phases: tuple[Phase, ...]
    terminate: tuple[Guard, ...]  # task-level guards watched in every phase; "done" = success
    span: SourceSpan | None = None


@dataclass(frozen=True)
class Stage:
    """One step of the learning curriculum: run `task` `repeat` times learning only `learn`
    (with `settle`, at most `repeat` times: fewer once its force error stops falling)."""

    name: str
    task: str
    learn: tuple[str, ...]  # controller names whose vertices are updated in this stage
    repeat: int = 1
    span: SourceSpan | None = None
    settle: bool = False  # `repeat N until settled` (runtime/plan.py says when it is)


@dataclass(frozen=True)
class Program:
    """Everything a `.skill` file compiles to."""

    name: str
    source_path: str
    source_hash: str  # content_hash: sha256 of what the skill compiles to; stored with vertices
    controllers: dict[str, ControllerSpec]
    tasks: dict[str, Task]
    main_task: str  # the task run after the curriculum (and by `skilllang run` without one)
    curriculum: tuple[Stage, ...] = field(default_factory=tuple)
    scenario: str | None = None  # default scenario name the skill asks for, if any
    # what is legal but almost certainly a mistake (skilllang.compile.lint); about the source,
    # not what it compiles to: left out of equality and of the digest
    warnings: Diagnostics = field(default_factory=Diagnostics, compare=False, repr=False)
