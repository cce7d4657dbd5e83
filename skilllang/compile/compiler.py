"""The compiler: typed AST -> Program, with every semantic check reported in one pass."""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from skilllang.compile import program as P
from skilllang.compile.digest import digest
from skilllang.compile.inline import SequenceTable, cycles, inline, inlined_count, sequence_table
from skilllang.compile.lint import lint
from skilllang.compile.names import virtual_term_names
from skilllang.compile.units import (
    ANGLE,
    ANGULAR_SPEED,
    FORCE,
    LENGTH,
    SPEED,
    TIME,
    TORQUE,
    Dim,
    UnitError,
    describe,
    parse_unit,
)
from skilllang.fuzzy import Controller, LearningRule, Partition, vertices_from_rules
from skilllang.fuzzy.partition import virtual_per_end
from skilllang.syntax import ast
from skilllang.syntax.diagnostics import Diagnostic, Diagnostics, SkillErrors
from skilllang.syntax.fmt import quantity as quantity_text  # as written: `-10 N`

ARM_CHOICES = ("bolt_hand", "nut_hand", "both")
MAX_ORDER = 6  # order k means k^q active vertices per cycle; beyond 6 nobody gains anything
MAX_TERMS = 64  # per input
MAX_VERTICES = 200_000  # per controller, so that a typo cannot allocate gigabytes
MAX_COUNT = 100_000  # repeat counts, windows, halving periods
MAX_PHASES = 10_000  # per task after inlining: sequences doing each other twice grow fast

# signal name -> (dimension, needs an arm, needs an axis)
SIGNALS: dict[str, tuple[Dim, bool, bool]] = {
    "force": (FORCE, True, True),
    "torque": (TORQUE, True, True),
    "force_error": (FORCE, True, True),
    "torque_error": (TORQUE, True, True),
    "distance": (LENGTH, True, False),
    "drift": (LENGTH, True, True),
    "wrist_angle": (ANGLE, True, False),
    "time": (TIME, False, False),
    "travel": (LENGTH, True, False),
    "rotation": (ANGLE, True, False),
}

# Which settings each subtask takes, and which of them it needs.
PHASE_SETTINGS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "approach": (frozenset({"speed", "force", "torque", "using"}), frozenset({"speed"})),
    "spiral_search": (
        frozenset({"speed", "radius", "pitch", "force", "torque", "using"}),
        frozenset({"speed", "radius", "pitch"}),
    ),
    "notch_find": (frozenset({"speed", "force", "torque", "using"}), frozenset({"speed"})),
    "screw_in": (
        frozenset({"speed", "force", "torque", "using", "regrasp", "pitch"}),
        frozenset({"speed", "regrasp"}),
    ),
    "move": (frozenset({"speed", "by", "force", "torque", "using", "in"}),
             frozenset({"speed", "by"})),
    "rotate": (frozenset({"speed", "by", "force", "torque", "using"}), frozenset({"speed", "by"})),
    "hold": (frozenset({"for", "force", "torque", "using"}), frozenset()),
    "open": (frozenset({"for"}), frozenset()),
    "close": (frozenset({"for"}), frozenset()),
    "wait": (frozenset({"for"}), frozenset({"for"})),
}
ANGULAR_PHASES = frozenset({"notch_find", "screw_in", "rotate"})


MAX_WINDOW = 3600.0  # s: a guard's window is kept cycle by cycle; an hour is plenty (and the
# longest a phase may last by its `for` or its time-out: a simulated hour is minutes of wall time)


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """` (did you mean 'X'?)` for a near miss among `candidates`, else ''. Names are
    case-sensitive, so one that differs only in case (`fzerr` for `FzErr`) is the nearest."""
    names = list(candidates)
    same = [c for c in names if c.lower() == name.lower() and c != name]
    close = same or difflib.get_close_matches(name, names, n=1, cutoff=0.7)
    return f" (did you mean {close[0]!r}?)" if close else ""


def content_hash(program: P.Program) -> str:
    """sha256 of what the skill compiles to (controllers, tasks, curriculum; no positions, no
    path): saved vertices stay valid through `skilllang fmt` and comments, and any change to
    what the skill does invalidates them."""
    text = json.dumps(digest(program), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _option_key(opt: ast.PhaseOption) -> str:
    match opt:
        case ast.Setting():
            return opt.key
        case ast.Desired():
            return opt.kind
        case ast.Using():
            return "using"
        case ast.By():
            return "by"
        case ast.Regrasp():
            return "regrasp"
        case ast.Frame():
            return "in"
    raise TypeError(opt)  # pragma: no cover - the AST has no other options


@dataclass
class _Input:
    var: P.InputVar
    partition: Partition


@dataclass
class Declared:
    """Term names per input, singleton names and motion per output, as written in the file."""

    terms: dict[str, tuple[str, ...]] = field(default_factory=dict)
    singletons: dict[str, tuple[str, ...]] = field(default_factory=dict)
    motions: dict[str, str] = field(default_factory=dict)  # output -> translate or rotate
    # input -> virtual terms per end, from its order as written (None: the order is invalid)
    n_virtual: dict[str, int | None] = field(default_factory=dict)

    @classmethod
    def of(cls, inputs: Sequence[ast.InputDecl], outputs: Sequence[ast.OutputDecl]) -> Declared:
        """The names as written; of two declarations of one name the first counts."""
        declared = cls()
        for d in inputs:
            named = [o for o in d.options if isinstance(o, ast.Terms)]
            if named:  # a second 'terms' is an error of its own; the first one counts
                declared.terms.setdefault(d.name.text, tuple(t.text for t in named[0].names))
            declared.n_virtual.setdefault(d.name.text, declared_n_virtual(d))
        for d in outputs:
            declared.singletons.setdefault(d.name.text, tuple(s.name.text for s in d.singletons))
            if d.motion.kind.text in ("translate", "rotate"):
                declared.motions.setdefault(d.name.text, d.motion.kind.text)
        return declared


@dataclass(frozen=True)
class TermNames:
    """One input's term names as a rule may write them, indexed by basis function."""

    core: tuple[str, ...]
    n_virtual: int | None  # None: unknown (the input's order has an error of its own)

    @property
    def virtual(self) -> tuple[str, ...]:
        lo, hi = virtual_term_names(self.n_virtual or 0)
        return lo + hi

    def basis_index(self, name: str) -> int:
        """The basis index of a term: its place among the low virtual, core, high virtual."""
        lo, hi = virtual_term_names(self.n_virtual or 0)
        return (*lo, *self.core, *hi).index(name)

    def core_indices(self) -> list[int]:
        """What an input a rule leaves out matches: every core term, never a virtual one."""
        return list(range(self.n_virtual or 0, (self.n_virtual or 0) + len(self.core)))


def declared_n_virtual(decl: ast.InputDecl) -> int | None:
    """Virtual terms per end from the input's first `order` (default 3); None if invalid."""
    orders = [o.value for o in decl.options if isinstance(o, ast.Order)]
    order = orders[0].value if orders else 3.0
    if not (math.isfinite(order) and order == int(order) and 2 <= order <= MAX_ORDER):
        return None  # the order's own error is reported where it is written
    return virtual_per_end(int(order))


@dataclass
class Compiler:
    """One compilation of one file; `diags` collects every error found."""

    file: ast.SkillFile
    diags: list[Diagnostic] = field(default_factory=list)
    output_of: dict[str, P.OutputVar] = field(default_factory=dict)  # controller -> its output
    # each phase declaration compiled once, so an error in a sequence is reported once
    # however many tasks do it
    compiled: dict[ast.PhaseDecl, P.Phase | None] = field(default_factory=dict)
    # what each declared name is ('input', 'output', 'controller', 'task', 'sequence'), and
    # the controllers that read an input or drive an output: for the hint when a name is
    # used as another kind of thing (`using MoveZ`)
    kinds: dict[str, str] = field(default_factory=dict)
    users: dict[str, list[str]] = field(default_factory=dict)
    owners: dict[str, list[str]] = field(default_factory=dict)  # singleton -> its outputs

    # ---- helpers -------------------------------------------------------------------------
    def undefined(self, name: ast.Ident, what: str, candidates: Iterable[str],
                  prefix: str = "") -> None:
        """`'MoveZ' is an output, not a controller` with what to write instead, or `undefined
        controller 'ZCtrl'` with a near miss among `candidates` when the name is nothing else
        of the file."""
        kind = self.kinds.get(name.text)
        if kind is None or kind == what:
            self.error(name.span, f"{prefix}undefined {what} {name.text!r}"
                       f"{did_you_mean(name.text, candidates)}")
            return
        note = ""
        if what == "controller" and kind in ("input", "output"):
            users = self.users.get(name.text, [])
            verb = "reads" if kind == "input" else "drives"
            if len(users) == 1:
                note = f"the controller that {verb} it is {users[0]}: name that"
            elif users:
                note = f"the controllers that {verb[:-1]} it: {', '.join(users)}"
            else:
                note = "no controller uses it yet: 'controller NAME: OUTPUT from INPUT' is one"
        self.error(name.span, f"{prefix}{name.text!r} is {_article(kind)} {kind}, not "
                   f"{_article(what)} {what}", note)

    def error(self, span: ast.Span, message: str, note: str = "") -> None:
        self.diags.append(Diagnostic(self.file.path, span.line, span.column, message, note))

    def source_span(self, span: ast.Span) -> P.SourceSpan:
        return P.SourceSpan(self.file.path, span.line, span.column)

    def si(self, q: ast.Quantity, dims: Sequence[Dim], what: str,
           why: str = "") -> float | None:
        """The quantity in SI, or None (and an error) if its unit does not fit `dims`; `why`
        is the hint of that error: why these dimensions."""
        if not math.isfinite(q.value):
            self.error(q.span, f"{what}: the number {q.text} is out of range")
            return None
        if q.unit is None:
            self.error(q.span, f"{what}: {q.text} needs a unit", "expected " + " or ".join(
                describe(d) for d in dims))
            return None
        try:
            unit = parse_unit(q.unit)
        except UnitError as err:
            self.error(q.unit_span or q.span, f"{what}: {err}")
            return None
        if unit.dim not in dims:
            self.error(q.unit_span or q.span, f"{what}: {q.unit} is {describe(unit.dim)}, expected "
                       + " or ".join(describe(d) for d in dims), why)
            return None
        value = q.value * unit.scale
        if not math.isfinite(value):
            self.error(q.span, f"{what}: the number {q.text} is out of range")
            return None
        return value

    def positive(self, q: ast.Quantity, dim: Dim, what: str, message: str,
                 note: str = "") -> float | None:
        """`si` of a quantity that must be above zero; None (and `message` at it) if not."""
        value = self.si(q, [dim], what)
        if value is not None and not value > 0.0:
            self.error(q.span, message, note)
            return None
        return value

    def count(self, c: ast.Count, what: str, lo: int, hi: int = MAX_COUNT) -> int | None:
        """A whole number in [lo, hi]; one too large for a float (1e400) is out of range, not
        a fraction."""
        if math.isfinite(c.value) and c.value != int(c.value):
            self.error(c.span, f"{what} must be a whole number, got {c.text}")
            return None
        if not lo <= c.value <= hi:
            self.error(c.span, f"{what} must be between {lo} and {hi}, got {c.text}")
            return None
        return int(c.value)

    def unique(self, names: Iterable[ast.Ident], what: str,
               listed: bool = False) -> dict[str, ast.Ident]:
        """The first of each name; an error at every repeat. `listed`: the names refer to what
        is declared elsewhere (`using A, B`, `from`, a stage's `learn`), so a repeat is `WHAT
        names 'A' twice`, not a duplicate definition."""
        seen: dict[str, ast.Ident] = {}
        for n in names:
            if n.text in seen:
                first = seen[n.text].span
                if listed:
                    self.error(n.span, f"{what} names {n.text!r} twice", "name it once")
                    continue
                at = (f"line {first.line}" if first.line != n.span.line
                      else f"column {first.column} of this line")
                self.error(n.span, f"duplicate {what} {n.text!r} (first defined at {at})")
            else:
                seen[n.text] = n
        return seen

    def not_keywords(self, names: Iterable[ast.Ident], what: str) -> None:
        """IF, AND, THEN and IS (any case) cannot name a term or singleton: a rule naming it
        would be read wrongly (`THEN M Is` takes `Is` as the optional IS)."""
        for n in names:
            if n.text.upper() in ast.RULE_KEYWORDS:
                self.error(n.span, f"{n.text!r} is a keyword of rules and cannot name {what}",
                           "choose another name")

    def arm(self, name: ast.Ident) -> bool:
        if name.text not in P.ARMS:
            self.error(name.span, f"unknown arm {name.text!r}{did_you_mean(name.text, P.ARMS)}",
                       "expected bolt_hand or nut_hand")
            return False
        return True

    def axis(self, name: ast.Ident) -> bool:
        if name.text not in P.AXES:
            self.error(name.span, f"unknown axis {name.text!r}", "expected x, y or z")
            return False
        return True

    # ---- signals -------------------------------------------------------------------------
    def signal(self, sig: ast.Signal) -> tuple[P.SignalRef, Dim] | None:
        name = sig.name.text
        if name not in SIGNALS:
            self.error(sig.name.span, f"unknown signal {name!r}{did_you_mean(name, SIGNALS)}",
                       "expected one of " + ", ".join(SIGNALS))
            return None
        dim, needs_arm, needs_axis = SIGNALS[name]
        want = int(needs_arm) + int(needs_axis)
        if len(sig.args) != want:
            shape = {0: name, 1: f"{name}(arm)", 2: f"{name}(arm, axis)"}[want]
            takes = {0: "no arm or axis", 1: "an arm only", 2: "an arm and an axis"}[want]
            got = len(sig.args)
            self.error(sig.span, f"signal {name} takes {takes}, got {got} argument"
                       f"{'' if got == 1 else 's'}", f"write {shape}")
            return None
        arm = sig.args[0] if needs_arm else None
        axis = sig.args[1] if needs_axis else None
        ok = (arm is None or self.arm(arm)) & (axis is None or self.axis(axis))
        if not ok:
            return None
        ref = P.SignalRef(name, arm.text if arm else None, axis.text if axis else None)  # type: ignore[arg-type]
        return ref, dim

    # ---- inputs --------------------------------------------------------------------------
    def input(self, decl: ast.InputDecl) -> _Input | None:
        what = f"input {decl.name.text}"
        got = self.signal(decl.signal)
        dim = got[1] if got else None
        lo = self.si(decl.lo, [dim], f"{what} universe") if dim else None
        hi = self.si(decl.hi, [dim], f"{what} universe") if dim else None
        if lo is not None and hi is not None and not lo < hi:
            self.error(decl.lo.span, f"{what}: empty universe [{quantity_text(decl.lo)}, "
                       f"{quantity_text(decl.hi)}]", "the lower end must be below the upper end")
            lo = None
        by_kind: dict[type, list[ast.InputOption]] = {}
        for opt in decl.options:
            by_kind.setdefault(type(opt), []).append(opt)
        for kind, opts in by_kind.items():
            for extra in opts[1:]:
                word = {ast.Order: "order", ast.Granularity: "granularity", ast.Knots: "knots",
                        ast.Terms: "terms"}[kind]
                self.error(extra.span, f"{what}: '{word}' given twice")
        order = 3
        if ast.Order in by_kind:
            o = by_kind[ast.Order][0]
            order = self.count(o.value, f"{what}: the order", 2, MAX_ORDER) or 0  # type: ignore[union-attr]
        grans = by_kind.get(ast.Granularity, [])
        knots = by_kind.get(ast.Knots, [])
        terms = by_kind.get(ast.Terms, [])
        if grans and knots:
            self.error(knots[0].span, f"{what}: give either 'granularity' or 'knots', not both")
        elif not grans and not knots:
            self.error(decl.span, f"{what} has no partition",
                       "add 'granularity N' or 'knots v1, v2, ...'")
        if not terms:
            self.error(decl.span, f"{what} names no terms", "add 'terms Name1, Name2, ...'")
        partition: Partition | None = None
        n_core: int | None = None  # core terms the partition has, known even with a bad universe
        universe = lo is not None and hi is not None
        if grans and not knots:
            n = self.count(grans[0].value, f"{what}: the granularity", 2, MAX_TERMS)  # type: ignore[union-attr]
            if n is not None:
                n_core = n  # a granularity is the number of core terms, whatever the order
                if universe and order:
                    try:
                        partition = Partition.uniform(lo, hi, n, order)  # type: ignore[arg-type]
                    except ValueError as err:
                        self.error(grans[0].span, f"{what}: {err}")
                        n_core = None
        elif knots and not grans and dim is not None:
            kn: ast.Knots = knots[0]  # type: ignore[assignment]
            partition = self.knot_partition(kn, lo if universe else None,
                                            hi if universe else None, order, dim, what)
            if order and 2 <= len(kn.values) <= MAX_TERMS + 1:
                with contextlib.suppress(ValueError):  # its own error is reported
                    n_core = Partition.from_knots(range(len(kn.values)), order).n_core
        term_names: tuple[ast.Ident, ...] = terms[0].names if terms else ()  # type: ignore[union-attr]
        self.unique(term_names, f"term of {decl.name.text}")
        self.not_keywords(term_names, "a term")
        if terms and n_core is not None and len(term_names) != n_core:
            names = "1 name is" if len(term_names) == 1 else f"{len(term_names)} names are"
            self.error(terms[0].span, f"{what} has {n_core} terms in its partition, "
                       f"but {names} given",
                       "name the core terms only; the virtual end terms are generated")
            return None
        if partition is None or got is None or not terms or not universe:
            return None
        unit = decl.lo.unit or ""
        var = P.InputVar(decl.name.text, got[0], tuple(t.text for t in term_names), unit)
        return _Input(var, partition)

    def knot_partition(self, knots: ast.Knots, lo: float | None, hi: float | None, order: int,
                       dim: Dim, what: str) -> Partition | None:
        """The partition on these knots; every problem with them is reported. lo, hi None (a
        bad universe): the knots are checked on their own and no partition is made."""
        if len(knots.values) > MAX_TERMS + 1:
            self.error(knots.span, f"{what}: at most {MAX_TERMS + 1} knots")
            return None
        values = [self.si(q, [dim], f"{what} knot") for q in knots.values]
        known = [(q, float(v)) for q, v in zip(knots.values, values, strict=True) if v is not None]
        ok = len(known) == len(values)
        for (_, a), (q, b) in zip(known, known[1:], strict=False):
            if not b > a:
                self.error(q.span, f"{what}: knots must increase, {quantity_text(q)} does not")
                ok = False
        if len(values) < 2:
            self.error(knots.span, f"{what}: at least two knots (the universe's ends)")
            return None
        if lo is None or hi is None:
            return None
        tol = 1e-9 * max(abs(lo), abs(hi), 1e-12)
        if values[0] is not None and abs(values[0] - lo) > tol:
            self.error(knots.values[0].span, f"{what}: the first knot must be the universe's "
                       "lower end")
            ok = False
        if values[-1] is not None and abs(values[-1] - hi) > tol:
            self.error(knots.values[-1].span, f"{what}: the last knot must be the universe's "
                       "upper end")
            ok = False
        if not ok or not order:
            return None
        out = [v for _, v in known]
        out[0], out[-1] = lo, hi
        try:
            return Partition.from_knots(out, order)
        except ValueError as err:
            self.error(knots.span, f"{what}: {err}")
            return None

    # ---- outputs -------------------------------------------------------------------------
    def output(self, decl: ast.OutputDecl) -> P.OutputVar | None:
        what = f"output {decl.name.text}"
        kind, args = decl.motion.kind.text, decl.motion.args
        ok = True
        if kind == "translate":
            dim = LENGTH
            if len(args) != 2:
                self.error(decl.motion.span, f"{what}: translate takes an arm and an axis",
                           "write translate(bolt_hand, z)")
                return None
            ok = self.arm(args[0]) & self.axis(args[1])
            axis = args[1].text
        else:
            dim = ANGLE
            if len(args) not in (1, 2):
                self.error(decl.motion.span, f"{what}: rotate takes an arm",
                           "write rotate(bolt_hand): rotation about the approach axis")
                return None
            ok = self.arm(args[0])
            if len(args) == 2 and args[1].text != "z":
                self.error(args[1].span, f"{what}: rotation is about the approach axis z only")
                ok = False
            axis = "z"
        try:
            unit = parse_unit(decl.unit.text)
            if unit.dim != dim:
                self.error(decl.unit.span, f"{what}: {decl.unit.text} is {describe(unit.dim)}, "
                           f"{kind} needs {describe(dim)}")
                ok = False
        except UnitError as err:
            self.error(decl.unit.span, f"{what}: {err}")
            ok = False
        self.unique((s.name for s in decl.singletons), f"singleton of {decl.name.text}")
        self.not_keywords((s.name for s in decl.singletons), "a singleton")
        singletons: dict[str, float | None] = {}
        for s in decl.singletons:
            if s.value is None:
                singletons.setdefault(s.name.text, None)
                continue
            v = self.si(s.value, [dim], f"singleton {s.name.text}")
            if v is None:
                ok = False
            singletons.setdefault(s.name.text, v)
        if not ok:
            return None
        return P.OutputVar(decl.name.text, args[0].text, kind, axis, singletons,  # type: ignore[arg-type]
                           decl.unit.text)

    # ---- controllers ---------------------------------------------------------------------
    def controller(self, decl: ast.ControllerDecl, inputs: dict[str, _Input | None],
                   outputs: dict[str, P.OutputVar | None],
                   declared: Declared) -> P.ControllerSpec | None:
        """`inputs`, `outputs`: every declared variable (None where it has errors);
        `declared`: the term and singleton names as written, so that the rules are still
        checked when a variable they use has errors of its own."""
        what = f"controller {decl.name.text}"
        ok = True
        out_name = decl.output.text
        swapped = [n.text for n in decl.inputs if n.text in outputs]
        if out_name not in outputs:
            hint = " (it is an input)" if out_name in inputs else ""
            hint = hint or did_you_mean(out_name, outputs)
            note = (f"the output comes first: 'controller {decl.name.text}: {swapped[0]} from "
                    f"{out_name}'" if hint == " (it is an input)" and len(swapped) == 1
                    and len(decl.inputs) == 1 else "")
            self.error(decl.output.span, f"{what}: undefined output {out_name!r}{hint}", note)
            ok = False
        # a repeated name is one error (the duplicate), not a second one for the same word
        for name in self.unique(decl.inputs, f"{what}: 'from'", listed=True).values():
            if name.text not in inputs:
                hint = " (it is an output)" if name.text in outputs else ""
                self.error(name.span, f"{what}: undefined input {name.text!r}"
                           f"{hint or did_you_mean(name.text, inputs)}")
                ok = False
        if len(decl.inputs) > 6:
            self.error(decl.inputs[6].span, f"{what}: at most 6 inputs")
            ok = False
        out_var = outputs.get(out_name)
        names = declared
        motion = out_var.motion if out_var is not None else names.motions.get(out_name)
        learning = self.learning(decl.learn, motion) if decl.learn else None
        if learning is not None and learning.bound is not None and out_var is not None:
            over = [(k, v) for k, v in out_var.singletons.items()
                    if v is not None and abs(v) > learning.bound * (1 + 1e-12)]
            if over:
                bound = next(o for o in decl.learn.options if o.key == "bound")
                self.error(bound.span, f"{what}: learning bound is below the written "
                           f"singleton {over[0][0]!r} of {out_name!r}",
                           "the bound is the largest correction a learned vertex may make; "
                           "the written map must lie within it")
                learning = None
        # The rules are checked by name even when a variable they use has errors (its own
        # are reported where it is declared); names the compiler does not know are skipped.
        terms_of = [TermNames(names.terms[n.text], names.n_virtual.get(n.text))
                    if n.text in inputs and n.text in names.terms else None for n in decl.inputs]
        known_out = out_name in outputs
        position = {n.text: j for j, n in enumerate(decl.inputs)}
        # basis-index tuple (core or marginal) -> the singleton a rule gives it, and the rule
        written: dict[tuple[int, ...], tuple[str, ast.Rule]] = {}
        # a rule covers every term of an input it does not name: expand only a table of a
        # size the controller may have (its own size error comes below)
        expand = math.prod(len(t.core) if t else 0 for t in terms_of) <= MAX_VERTICES
        for rule in decl.rules:
            combos = self.rule_combos(rule, decl, terms_of, out_name if known_out else None,
                                      names.singletons.get(out_name) if known_out else None,
                                      position, expand)
            if combos is None:
                continue
            singleton = rule.singleton.text
            for combo in combos:
                prev = written.get(combo)
                if prev and prev[0] != singleton:
                    self.error(rule.span, f"{what}: this rule gives {singleton} where the rule "
                               f"at line {prev[1].span.line} gives {prev[0]}")
                    break
                written[combo] = (singleton, rule)
        if not ok:
            return None
        ins = [inputs[n.text] for n in decl.inputs]
        out = outputs[out_name]
        if out is None or any(i is None for i in ins):
            return None  # their own errors are already reported
        ins_ok = [i for i in ins if i is not None]
        parts = [i.partition for i in ins_ok]
        n_vertices = math.prod(p.n_basis for p in parts)
        if n_vertices > MAX_VERTICES:
            self.error(decl.span, f"{what} would have {n_vertices} vertices (at most "
                       f"{MAX_VERTICES}); use fewer terms or inputs")
            return None
        named = {combo: single for combo, (single, _rule) in written.items()}
        vertices = vertices_from_rules(
            {combo: out.singletons.get(single) or 0.0 for combo, single in named.items()}, parts)
        core_rules = frozenset(c for c in named if all(i in p.core_range
                                                       for i, p in zip(c, parts, strict=True)))
        controller = Controller(decl.name.text, parts, vertices)
        return P.ControllerSpec(decl.name.text, tuple(i.var for i in ins_ok), out, controller,
                                core_rules, learning, self.source_span(decl.span),
                                rule_singletons=named, marginal_rules=frozenset(named) - core_rules)

    def rule_combos(self, rule: ast.Rule, decl: ast.ControllerDecl,
                    terms_of: Sequence[TermNames | None], out_name: str | None,
                    singletons: Sequence[str] | None, position: dict[str, int],
                    expand: bool) -> list[tuple[int, ...]] | None:
        """Basis-index tuples a rule covers; an input it does not mention means any core term,
        and a virtual term (`<lo>`) reaches marginal vertices. `terms_of[j]`: the term names of
        input j; None (names unknown) skips their check, as out_name None (an undefined output)
        skips the check of the rule's output."""
        what = f"controller {decl.name.text}"
        ok = True
        if out_name is not None and rule.output.text != out_name:
            self.error(rule.output.span, f"{what} drives {out_name}, not {rule.output.text}")
            ok = False
        elif singletons is not None and rule.singleton.text not in singletons:
            others = [o for o in self.owners.get(rule.singleton.text, []) if o != out_name]
            self.error(rule.singleton.span, f"{rule.singleton.text!r} is not a singleton of "
                       f"output {out_name}{did_you_mean(rule.singleton.text, singletons)}",
                       "its singletons: " + ", ".join(singletons)
                       + (f" ({rule.singleton.text} is one of {', '.join(others)}: declare "
                          f"one for {out_name} too)" if others else ""))
            ok = False
        choice: list[list[int]] = [t.core_indices() if t else [] for t in terms_of]
        seen: set[str] = set()
        for cond in rule.conditions:
            name = cond.input.text
            if name not in position:
                listed = [n.text for n in decl.inputs]
                if name == decl.output.text:
                    pass  # `C: FzErr from MoveZ`, the two swapped: an error of the 'from' line
                elif self.kinds.get(name) == "input":  # declared, but not after this 'from'
                    self.error(cond.input.span, f"{what} does not read input {name}",
                               f"add it after 'from' to write rules on it: 'controller "
                               f"{decl.name.text}: {decl.output.text} from "
                               f"{', '.join([*listed, name])}'")
                else:
                    self.error(cond.input.span, f"{what} has no input {name!r}"
                               f"{did_you_mean(name, position)}",
                               "its inputs: " + ", ".join(listed))
                ok = False
                continue
            if name in seen:
                self.error(cond.input.span, f"input {name} appears twice in this rule")
                ok = False
                continue
            seen.add(name)
            terms = terms_of[position[name]]
            if terms is None or (cond.virtual and terms.n_virtual is None):
                ok = False  # the names, or the order, have errors of their own
                continue
            if cond.virtual and cond.term.text not in terms.virtual:
                self.error(cond.term.span, f"{cond.term.text!r} is not a virtual term of input "
                           f"{name}{did_you_mean(cond.term.text, terms.virtual)}",
                           "its virtual terms: " + ", ".join(terms.virtual) if terms.virtual
                           else "an input of order 2 has no virtual terms; its terms: "
                           + ", ".join(terms.core))
                ok = False
                continue
            if not cond.virtual and cond.term.text not in terms.core:
                self.error(cond.term.span, f"{cond.term.text!r} is not a term of input {name}"
                           f"{did_you_mean(cond.term.text, terms.core)}",
                           "its terms: " + ", ".join(terms.core))
                ok = False
                continue
            choice[position[name]] = [terms.basis_index(cond.term.text)]
        if not ok:
            return None
        return list(itertools.product(*choice)) if expand else []

    def learning(self, clause: ast.LearnClause, motion: str | None) -> LearningRule | None:
        """`motion`: 'translate' or 'rotate', what the controller's output drives; None when
        that is not known (the output has errors), so either kind's units are accepted."""
        kind = clause.kind.text
        ok = True
        if kind not in ("a", "b", "c"):
            self.error(clause.kind.span, f"unknown learning rule {kind!r}", "expected a, b or c")
            ok = False
        opts: dict[str, ast.LearnOption] = {}
        for opt in clause.options:
            if opt.key in opts:
                self.error(opt.span, f"learning option '{opt.key}' given twice")
                ok = False
            opts.setdefault(opt.key, opt)
        only = {"gamma": "b", "oscillation": "c", "window": "c"}
        for key, rule in only.items():
            if key in opts and kind in ("a", "b", "c") and kind != rule:
                self.error(opts[key].span, f"'{key}' applies to learning rule {rule} only")
                ok = False
        # A translation learns from the force error along its axis, a rotation from the torque
        # error about approach (runtime.interpreter.output_error): the rate's unit follows.
        rotate = motion == "rotate"
        kinds = [(ANGLE, TORQUE) if rotate else (LENGTH, FORCE)]
        if motion is None:
            kinds = [(LENGTH, FORCE), (ANGLE, TORQUE)]
        rate_dims: list[Dim] = [tuple(o - e for o, e in zip(out_dim, error_dim, strict=True))  # type: ignore[misc]
                                for out_dim, error_dim in kinds]
        values: dict[str, float] = {}
        why = ("" if motion is None else "the output rotates, so the controller learns from "
               "the torque error: a rate is deg of correction per N*m of error" if rotate else
               "the output translates, so the controller learns from the force error: a rate "
               "is mm of correction per N of error")
        for key in ("rate", "min", "oscillation"):
            if key in opts:
                v = self.si(opts[key].value, rate_dims, f"learning {key}", why)  # type: ignore[arg-type]
                if v is None or v < 0:
                    if v is not None:
                        self.error(opts[key].span, f"learning {key} must not be negative")
                    ok = False
                else:
                    values[key] = v
        if "bound" in opts:  # in the output's unit: the largest learned correction a cycle
            out_dims = [out_dim for out_dim, _ in kinds]
            v = self.si(opts["bound"].value, out_dims, "learning bound",  # type: ignore[arg-type]
                        "the bound is a correction per cycle, in the output's unit")
            if v is None or not v > 0:
                if v is not None:
                    self.error(opts["bound"].span, "learning bound must be positive")
                ok = False
            else:
                values["bound"] = v
        if "leak" in opts:  # a fraction of the way back to the written map, per firing
            q = opts["leak"].value
            assert isinstance(q, ast.Quantity)
            if q.unit is not None:
                self.error(q.unit_span or q.span, f"learning leak: {q.text} takes no unit",
                           "the leak is the fraction of the way back to the written vertex a "
                           "cycle, e.g. 'leak 0.02'")
                ok = False
            elif not (math.isfinite(q.value) and 0.0 < q.value < 1.0):
                self.error(q.span, "learning leak must be a fraction between 0 and 1",
                           "the fraction of the way back to the written vertex a cycle, "
                           "e.g. 'leak 0.02'")
                ok = False
            else:
                values["leak"] = q.value
        # Two options in the error's unit: the leak's error (e-modification: the leak is S at an
        # error of E, 0 at none) and the dead zone (errors under it teach nothing).
        error_dims = [error_dim for _, error_dim in kinds]
        unit = "in the unit the controller learns from (N for a translation, N*m for a rotation)"
        for key, what, hint, message in (
                ("leak_per", "learning leak's error",
                 f"'leak S per E': the leak is S at an error of E, {unit}",
                 "the learning leak's error must be positive"),
                ("deadzone", "learning dead zone", f"the dead zone is an error, {unit}",
                 "learning dead zone must be positive")):
            if key in opts:
                v = self.si(opts[key].value, error_dims, what, hint)  # type: ignore[arg-type]
                if v is None or not v > 0:
                    if v is not None:
                        self.error(opts[key].span, message)
                    ok = False
                else:
                    values[key] = v
        if "rate" not in opts:
            self.error(clause.span, "the learn clause needs a rate",
                       "e.g. 'rate 0.01 mm/N'" if not rotate else "e.g. 'rate 0.01 deg/(N*m)'")
            ok = False
        if "gamma" in opts:
            gamma_dims = [tuple(e - 3 * ln for e, ln in zip(error_dim, LENGTH, strict=True))
                          for _, error_dim in kinds]
            v = self.si(opts["gamma"].value, gamma_dims, "anti-drift gamma")  # type: ignore[arg-type]
            if v is None or v < 0:
                if v is not None:
                    self.error(opts["gamma"].span, "anti-drift gamma must not be negative")
                ok = False
            else:
                values["gamma"] = v
        ints: dict[str, int] = {}
        for key, lo in (("halve_every", 1), ("window", 0)):
            if key in opts:
                n = self.count(opts[key].value, f"learning '{key.replace('_', ' ')}'", lo)  # type: ignore[arg-type]
                if n is None:
                    ok = False
                else:
                    ints[key] = n
        sign = -1.0 if "sign" in opts and opts["sign"].value == "-" else 1.0
        if "rate" in values and values.get("min", 0.0) > values["rate"]:
            self.error(opts["min"].span, "learning min must not exceed the rate",
                       "the schedule halves the rate down to the minimum")
            ok = False
        if not ok:
            return None
        try:
            return LearningRule(kind=kind, rate=values["rate"],  # type: ignore[arg-type]
                                rate_min=values.get("min", 0.0),
                                halve_every=ints.get("halve_every"),
                                gamma=values.get("gamma", 0.0),
                                rate_osc=values.get("oscillation"),
                                window=ints.get("window", 2), sign=sign,
                                bound=values.get("bound"), leak=values.get("leak"),
                                leak_per=values.get("leak_per"),
                                deadzone=values.get("deadzone"))
        except ValueError as err:
            self.error(clause.span, str(err))
            return None

    # ---- guards --------------------------------------------------------------------------
    def guard(self, cond: ast.Cond, outcome: str, label: ast.Ident | None,
              span: ast.Span) -> P.Guard | None:
        where = self.source_span(span)
        if isinstance(cond, ast.AllOf):
            # every part is checked (all their errors reported); the first carries the rest
            parts = [self.guard(c, outcome, label, span) for c in cond.conds]
            if any(p is None for p in parts):
                return None
            first, *rest = parts
            assert first is not None
            return dataclasses.replace(first, also=tuple(rest))  # type: ignore[arg-type]
        if isinstance(cond, ast.Timeout):
            v = self.si(cond.duration, [TIME], "time-out")
            if v is None:
                return None
            if not 0.0 < v <= MAX_WINDOW:  # `fail after 1e6 s` would run for days
                self.error(cond.duration.span, "a time-out must be longer than 0 s and at "
                           f"most {MAX_WINDOW:g} s")
                return None
            return P.Guard("timeout", None, ">=", v, 0.0, outcome,  # type: ignore[arg-type]
                           label.text if label else "timeout", where)
        got = self.signal(cond.signal)
        if got is None:
            return None
        ref, dim = got
        value = self.si(cond.value, [dim], f"guard on {ref.written()}")
        op = cond.op
        if cond.absolute:
            op = "abs>" if ">" in op else "abs<"
        if isinstance(cond, ast.Impulse | ast.Mean):
            kind = "impulse" if isinstance(cond, ast.Impulse) else "mean"
            window = self.si(cond.window, [TIME], f"{kind} window")
            if value is None or window is None:
                return None
            if not 0.0 < window <= MAX_WINDOW:
                self.error(cond.window.span, f"the {kind} window must be longer than zero and "
                           f"at most {MAX_WINDOW:g} s")
                return None
            return P.Guard(kind, ref, op, value, window, outcome,  # type: ignore[arg-type]
                           label.text if label else kind, where)
        held = 0.0
        if cond.held is not None:
            h = self.si(cond.held, [TIME], "guard duration")
            if h is None:
                return None
            if not 0.0 < h <= MAX_WINDOW:
                self.error(cond.held.span, "a guard's 'for' duration must be longer than 0 s "
                           f"and at most {MAX_WINDOW:g} s")
                return None
            held = h
        if value is None:
            return None
        return P.Guard("threshold", ref, op, value, held, outcome,  # type: ignore[arg-type]
                       label.text if label else ref.kind, where)

    # ---- phases and tasks ----------------------------------------------------------------
    def phase(self, decl: ast.PhaseDecl, controllers: set[str]) -> P.Phase | None:
        """The phase as written, named by its kind (the task renames it)."""
        kind = decl.kind.text
        allowed, needed = PHASE_SETTINGS[kind]
        ok = True
        arms: tuple[str, ...] = ()
        if decl.arm is None:
            if kind != "wait":
                self.error(decl.kind.span, f"{kind}: which arm?",
                           f"write {kind} bolt_hand, {kind} nut_hand or {kind} both")
                ok = False
        elif kind == "wait":  # a wait moves no arm; an arm named there would mean nothing
            self.error(decl.arm.span, "wait takes no arm", "write 'wait for 1 s'")
            ok = False
        elif decl.arm.text == "both":
            arms = P.ARMS
        elif decl.arm.text in P.ARMS:
            arms = (decl.arm.text,)
        else:
            self.error(decl.arm.span, f"unknown arm {decl.arm.text!r}"
                       f"{did_you_mean(decl.arm.text, ARM_CHOICES)}",
                       "expected bolt_hand, nut_hand or both")
            ok = False
        given: dict[str, ast.PhaseOption] = {}
        for opt in decl.options:
            key = _option_key(opt)
            if key not in allowed:
                self.error(opt.span, f"{kind} takes no '{key}'",
                           ("it takes " + ", ".join(f"'{k}'" for k in sorted(allowed)))
                           if allowed else "it takes no settings")
                ok = False
                continue
            # a desired force/torque may be given once per axis, every other setting once
            slot = f"{key} {opt.axis.text}" if isinstance(opt, ast.Desired) else key
            if slot in given:
                self.error(opt.span, f"{kind}: '{slot}' given twice")
                ok = False
                continue
            given[slot] = opt
        for key in sorted(needed - set(given)):
            self.error(decl.kind.span, f"{kind} needs '{key}'", _EXAMPLES.get((kind, key), ""))
            ok = False
        params: dict[str, float] = {}
        desired_force: dict[tuple[str, str], float] = {}
        desired_torque: dict[tuple[str, str], float] = {}
        using: tuple[str, ...] = ()
        frame = "tool"
        for opt in given.values():
            match opt:
                case ast.Setting(key="speed"):
                    angular = kind in ANGULAR_PHASES
                    v = self.positive(opt.value, ANGULAR_SPEED if angular else SPEED,
                                      f"{kind} speed", f"{kind}: the speed must be positive")
                    ok &= self._put(params, "angular_speed" if angular else "speed", v)
                case ast.Setting(key="radius" | "pitch"):
                    what = "thread" if kind == "screw_in" else "spiral"
                    v = self.positive(opt.value, LENGTH, f"{what} {opt.key}",
                                      f"{what} {opt.key} must be positive")
                    ok &= self._put(params, opt.key, v)
                case ast.Setting(key="for"):
                    v = self.si(opt.value, [TIME], f"{kind} duration")
                    if v is not None and not 0.0 <= v <= MAX_WINDOW:
                        self.error(opt.value.span, f"{kind}: the duration must be at least 0 s "
                                   f"and at most {MAX_WINDOW:g} s")
                        v = None
                    ok &= self._put(params, "duration", v)
                case ast.Desired():
                    dim = FORCE if opt.kind == "force" else TORQUE
                    v = self.si(opt.value, [dim], f"desired {opt.kind}")
                    if not self.axis(opt.axis) or v is None:
                        ok = False
                        continue
                    target = desired_force if opt.kind == "force" else desired_torque
                    for arm in arms:
                        target[(arm, opt.axis.text)] = v
                case ast.Using():
                    named = self.unique(opt.controllers, f"{kind}: 'using'", listed=True)
                    for c in named.values():
                        if c.text not in controllers:
                            self.undefined(c, "controller", controllers)
                            ok = False
                            continue
                        out = self.output_of.get(c.text)
                        if arms and out is not None and out.arm not in arms:
                            # it would move an arm this phase does not name
                            self.error(c.span, f"{c.text} drives {out.arm}, but this {kind} "
                                       f"moves {' and '.join(arms)}",
                                       f"write '{kind} {out.arm}' or '{kind} both', or use a "
                                       f"controller of {' and '.join(arms)}")
                            ok = False
                    using = tuple(dict.fromkeys(c.text for c in opt.controllers))
                case ast.By():
                    ok &= self.offsets(opt, kind, params)
                case ast.Regrasp():
                    m = self.positive(opt.margin, ANGLE, "regrasp margin",
                                      "the regrasp margin must be positive",
                                      "the wrist opens this far before its limit")
                    ok &= self._put(params, "regrasp_margin", m)
                    if opt.back is not None:
                        b = self.positive(opt.back, ANGLE, "regrasp back",
                                          "the regrasp back turn must be positive",
                                          "the open hand turns back by this angle")
                        ok &= self._put(params, "regrasp_back", b)
                case ast.Frame():
                    if opt.name.text not in ("tool", "world"):
                        self.error(opt.name.span, f"unknown frame {opt.name.text!r}",
                                   "expected tool or world")
                        ok = False
                    frame = opt.name.text
        ok &= self.distinct_axes(decl, using)
        guards = []
        for g in decl.guards:
            compiled = self.guard(g.cond, g.outcome, g.label, g.span)
            ok &= compiled is not None
            if compiled is not None:
                guards.append(compiled)
        if not ok:
            return None
        return P.Phase(kind, kind, arms, using, desired_force, desired_torque,  # type: ignore[arg-type]
                       params, tuple(guards), frame, self.source_span(decl.span))  # type: ignore[arg-type]

    def distinct_axes(self, decl: ast.PhaseDecl, using: tuple[str, ...]) -> bool:
        """Two active controllers must not drive the same axis of the same arm (they would add)."""
        seen: dict[tuple[str, str, str], str] = {}
        ok = True
        for name in using:
            out = self.output_of.get(name)
            if out is None:
                continue
            key = (out.arm, out.motion, out.axis)
            if key in seen:
                opt = next(o for o in decl.options if isinstance(o, ast.Using))
                self.error(opt.span, f"{seen[key]} and {name} both drive {out.motion} "
                           f"{out.arm} {out.axis} in this {decl.kind.text}",
                           "activate one controller per axis")
                ok = False
            seen[key] = name
        return ok

    @staticmethod
    def _put(params: dict[str, float], key: str, value: float | None) -> bool:
        if value is None:
            return False
        params[key] = value
        return True

    def offsets(self, opt: ast.By, kind: str, params: dict[str, float]) -> bool:
        ok = True
        if kind == "rotate":
            if len(opt.offsets) != 1 or opt.offsets[0].axis is not None:
                self.error(opt.span, "rotate turns about the approach axis only",
                           "write 'by 90 deg'")
                return False
            return self._put(params, "angle", self.si(opt.offsets[0].value, [ANGLE],
                                                      "rotation angle"))
        seen: set[str] = set()
        for off in opt.offsets:
            if off.axis is None:
                self.error(off.span, "move needs an axis per offset", "write 'by z 20 mm'")
                ok = False
                continue
            if not self.axis(off.axis):
                ok = False
                continue
            if off.axis.text in seen:
                self.error(off.axis.span, f"axis {off.axis.text} given twice")
                ok = False
                continue
            seen.add(off.axis.text)
            ok &= self._put(params, f"offset_{off.axis.text}",
                            self.si(off.value, [LENGTH], "move offset"))
        for axis in P.AXES:
            params.setdefault(f"offset_{axis}", 0.0)
        return ok

    def compiled_phase(self, decl: ast.PhaseDecl, controllers: set[str]) -> P.Phase | None:
        """The phase as written (named by its kind; the task renames it), compiled once."""
        if decl not in self.compiled:
            self.compiled[decl] = self.phase(decl, controllers)
        return self.compiled[decl]

    def do_step(self, do: ast.DoStep, table: SequenceTable, tasks: set[str]) -> bool:
        """Whether `do NAME` names a sequence; if not, the error at NAME."""
        name = do.name.text
        if name in table:
            return True
        if name in tasks:
            self.error(do.name.span, f"{name!r} is a task; 'do' takes a sequence",
                       "write the subtasks the tasks share as 'sequence NAME' and 'do NAME' "
                       "in each task")
            return False
        hint = did_you_mean(name, table)
        self.error(do.name.span, f"undefined sequence {name!r}{hint}",
                   "" if hint else f"declare it: 'sequence {name}' followed by its subtasks")
        return False

    def sequence(self, decl: ast.SequenceDecl, table: SequenceTable, tasks: set[str],
                 controllers: set[str]) -> None:
        """Every check of a sequence, once, whether or not a task does it: its phases are
        compiled here, and inlining only renames them."""
        name = decl.name.text
        if not any(isinstance(s, ast.PhaseDecl | ast.DoStep) for s in decl.steps):
            self.error(decl.name.span, f"sequence {name} has no subtasks")
        for step in decl.steps:
            match step:
                case ast.Terminate():
                    self.error(step.span, f"'terminate on' is task-level: it cannot be in "
                               f"sequence {name}", "it is watched during the whole task: write "
                               f"it in the task that does {name}")
                case ast.DoStep():
                    self.do_step(step, table, tasks)
                case ast.PhaseDecl():
                    self.compiled_phase(step, controllers)

    def task(self, decl: ast.TaskDecl, controllers: set[str], table: SequenceTable,
             skip: frozenset[ast.DoStep], tasks: set[str]) -> P.Task | None:
        """`table`: the sequences a `do` may name; `skip`: the `do`s that close a cycle
        (reported where they are written); `tasks`: every task's name."""
        terminate: list[P.Guard] = []
        ok = True
        for step in decl.steps:
            if isinstance(step, ast.Terminate):
                g = self.guard(step.cond, "done", step.label, step.span)
                ok &= g is not None
                if g is not None:
                    terminate.append(g)
            elif isinstance(step, ast.DoStep):
                ok &= self.do_step(step, table, tasks)
        if not any(isinstance(s, ast.PhaseDecl | ast.DoStep) for s in decl.steps):
            self.error(decl.name.span, f"task {decl.name.text} has no subtasks")
            ok = False
        n = inlined_count(decl.steps, table, skip)
        if n > MAX_PHASES:
            self.error(decl.name.span, f"task {decl.name.text} has {n} subtasks with its "
                       f"sequences written out (at most {MAX_PHASES})")
            return None
        phases: list[P.Phase] = []
        counts: dict[str, int] = {}
        for item in inline(decl.steps, table, skip):
            # named over the task with its sequences inlined: the Program of the task written out
            kind = item.decl.kind.text
            counts[kind] = counts.get(kind, 0) + 1
            name = kind if counts[kind] == 1 else f"{kind}_{counts[kind]}"
            phase = self.compiled_phase(item.decl, controllers)
            ok &= phase is not None
            if phase is not None:
                via = tuple(P.Via(d.name.text, self.source_span(d.span)) for d in item.via)
                phases.append(dataclasses.replace(phase, name=name, via=via))
        if not ok:
            return None
        return P.Task(decl.name.text, tuple(phases), tuple(terminate),
                      self.source_span(decl.span))

    def name_clashes(self, tasks: Sequence[ast.TaskDecl],
                     sequences: Sequence[ast.SequenceDecl]) -> None:
        """A task and a sequence of one name: an error at the later of the two. `do` names
        a sequence, `main` and a stage a task, and the reader should not have to know which."""
        first_task = {d.name.text: d.name for d in reversed(tasks)}
        first_sequence = {d.name.text: d.name for d in reversed(sequences)}
        for name in sorted(first_task.keys() & first_sequence.keys()):
            pair = sorted([(first_task[name], "task"), (first_sequence[name], "sequence")],
                          key=lambda p: (p[0].span.line, p[0].span.column))
            (earlier, earlier_kind), (later, later_kind) = pair
            self.error(later.span, f"{later_kind} {name!r} has the name of the {earlier_kind} "
                       f"at line {earlier.span.line}",
                       "a task and a sequence cannot share a name: rename one")

    def not_a_sequence(self, name: ast.Ident, table: SequenceTable, what: str,
                       runs: str) -> bool:
        """True (after the error) when `main` or a stage names a sequence, not a task."""
        if name.text not in table:
            return False
        self.error(name.span, f"{what}: {name.text!r} is a sequence, not a task",
                   f"{runs} a task: write a task with 'do {name.text}' in it and name that")
        return True

    # ---- curriculum ----------------------------------------------------------------------
    def stage(self, decl: ast.StageDecl, tasks: set[str],
              specs: dict[str, ast.ControllerDecl], table: SequenceTable) -> P.Stage | None:
        ok = True
        if decl.task.text not in tasks:
            if not self.not_a_sequence(decl.task, table, f"stage {decl.name.text}",
                                       "a stage practises"):
                self.undefined(decl.task, "task", tasks, f"stage {decl.name.text}: ")
            ok = False
        learns = self.unique(decl.learn, f"stage {decl.name.text}: 'learn'", listed=True)
        for c in learns.values():
            if c.text not in specs:
                self.undefined(c, "controller", specs, f"stage {decl.name.text}: ")
                ok = False
            elif specs[c.text].learn is None:
                self.error(c.span, f"stage {decl.name.text}: controller {c.text} has no "
                           "learn clause, so it cannot learn", "add 'learn rule a rate ...'")
                ok = False
        repeat = 1
        if decl.repeat is not None:
            n = self.count(decl.repeat, f"stage {decl.name.text}: repeat", 1)
            ok &= n is not None
            repeat = n or 1
            if decl.settle is not None and n is not None and n < 2:
                self.error(decl.repeat.span, f"stage {decl.name.text}: 'repeat {n} until "
                           "settled' runs at most once, so nothing can settle",
                           "a stage settles when a step's force error is compared with the "
                           "step's before it: repeat at least 2")
                ok = False
        if not ok:
            return None
        return P.Stage(decl.name.text, decl.task.text, tuple(dict.fromkeys(c.text for c in
                       decl.learn)), repeat, self.source_span(decl.span),
                       settle=decl.settle is not None)

    # ---- the file ------------------------------------------------------------------------
    def index_names(self, ins: Sequence[ast.InputDecl], outs: Sequence[ast.OutputDecl],
                    ctls: Sequence[ast.ControllerDecl], tasks: Sequence[ast.TaskDecl],
                    seqs: Sequence[ast.SequenceDecl]) -> None:
        """Fill `kinds`, `owners` and `users`, for the hint when a name is used as another
        kind of thing. A name declared as two kinds counts as the later kind of this order:
        sequence, task, controller, output, input (wherever each is written)."""
        for kind, decls in (("sequence", seqs), ("task", tasks), ("controller", ctls),
                            ("output", outs), ("input", ins)):
            self.kinds.update((d.name.text, kind) for d in decls)
        for d in outs:
            for sing in d.singletons:
                self.owners.setdefault(sing.name.text, []).append(d.name.text)
        for d in ctls:
            for used in (d.output, *d.inputs):
                users = self.users.setdefault(used.text, [])
                if d.name.text not in users:
                    users.append(d.name.text)

    def program(self) -> P.Program | None:
        heads: dict[str, list[ast.NameDecl]] = {"skill": [], "scenario": [], "main": []}
        for it in self.file.of(ast.NameDecl):
            heads[it.keyword].append(it)
        for word, decls in heads.items():
            for extra in decls[1:]:
                self.error(extra.span, f"'{word}' given twice (first at line "
                           f"{decls[0].span.line})")
        in_decls, out_decls = self.file.of(ast.InputDecl), self.file.of(ast.OutputDecl)
        ctl_decls, task_decls = self.file.of(ast.ControllerDecl), self.file.of(ast.TaskDecl)
        sequence_decls = self.file.of(ast.SequenceDecl)
        curricula = self.file.of(ast.CurriculumDecl)
        stages = [s for it in curricula for s in it.stages]
        for extra in curricula[1:]:
            self.error(extra.span, "only one curriculum per skill")
        self.unique([d.name for d in in_decls + out_decls], "variable")  # type: ignore[operator]
        self.unique([d.name for d in ctl_decls], "controller")
        self.unique([d.name for d in task_decls], "task")
        self.unique([d.name for d in sequence_decls], "sequence")
        self.name_clashes(task_decls, sequence_decls)
        self.unique([s.name for s in stages], "stage")

        self.index_names(in_decls, out_decls, ctl_decls, task_decls, sequence_decls)

        inputs: dict[str, _Input | None] = {}
        for d in in_decls:
            inputs.setdefault(d.name.text, self.input(d))
        # every declaration is compiled, a duplicate too, for its own errors; the first counts
        outputs: dict[str, P.OutputVar | None] = {}
        for d in out_decls:
            outputs.setdefault(d.name.text, self.output(d))
        declared = Declared.of(in_decls, out_decls)
        ctl_by_name = {d.name.text: d for d in reversed(ctl_decls)}
        specs: dict[str, P.ControllerSpec | None] = {}
        for d in ctl_decls:
            spec = self.controller(d, inputs, outputs, declared)
            specs.setdefault(d.name.text, spec)
        self.output_of = {n: s.output for n, s in specs.items() if s is not None}
        # sequences first: each is checked once, where it is written, before tasks do it
        table = sequence_table(sequence_decls)
        task_names = {d.name.text for d in task_decls}
        for d in sequence_decls:  # a duplicate too, for its own errors; the first one counts
            self.sequence(d, table, task_names, set(ctl_by_name))
        loops = cycles(table)
        for loop in loops:
            self.error(loop.do.name.span, f"'do {loop.do.name.text}' makes a cycle: "
                       + " -> ".join(loop.names),
                       "a sequence cannot do itself, directly or through another")
        skip = frozenset(loop.do for loop in loops)
        tasks: dict[str, P.Task | None] = {}
        for d in task_decls:
            tasks.setdefault(d.name.text, self.task(d, set(ctl_by_name), table, skip,
                                                    task_names))
        curriculum = []
        for s in stages:
            compiled = self.stage(s, set(tasks), ctl_by_name, table)
            if compiled is not None:
                curriculum.append(compiled)

        main = heads["main"][0] if heads["main"] else None
        main_task = ""
        if main is not None:
            main_task = main.name.text
            if main_task not in tasks and not self.not_a_sequence(main.name, table, "main",
                                                                   "main runs"):
                self.undefined(main.name, "task", tasks, "main: ")
        elif len({d.name.text for d in task_decls}) == 1:  # one task (maybe duplicated: that
            main_task = task_decls[0].name.text  # error is reported where it repeats)
        else:
            at = task_decls[-1].span if task_decls else ast.Span(1, 1, 1, 1)
            if task_decls:
                self.error(at, "which task is the main one?", "add 'main TASK_NAME'")
            elif not self.file.source.strip():  # `touch x.skill`, a redirect that failed
                self.error(at, "the file is empty", "a skill needs at least 'task NAME' "
                           "with subtasks")
            else:
                self.error(at, "the skill has no task", "add 'task NAME' with subtasks")
        if self.diags:
            return None
        skill = heads["skill"][0].name.text if heads["skill"] else _stem(self.file.path)
        scenario = heads["scenario"][0].name.text if heads["scenario"] else None
        program = P.Program(
            name=skill,
            source_path=self.file.path,
            source_hash="",
            controllers={k: v for k, v in specs.items() if v is not None},
            tasks={k: v for k, v in tasks.items() if v is not None},
            main_task=main_task,
            curriculum=tuple(curriculum),
            scenario=scenario,
        )
        return dataclasses.replace(program, source_hash=content_hash(program))


_EXAMPLES: dict[tuple[str, str], str] = {
    ("approach", "speed"): "e.g. 'speed 5 mm/s'",
    ("spiral_search", "speed"): "e.g. 'speed 2 mm/s'",
    ("spiral_search", "radius"): "e.g. 'radius 3 mm'",
    ("spiral_search", "pitch"): "e.g. 'pitch 0.5 mm'",
    ("notch_find", "speed"): "e.g. 'speed 30 deg/s'",
    ("screw_in", "speed"): "e.g. 'speed 60 deg/s'",
    ("screw_in", "regrasp"): "e.g. 'regrasp margin 5 deg back 170 deg'",
    ("move", "speed"): "e.g. 'speed 10 mm/s'",
    ("move", "by"): "e.g. 'by x 100 mm, z 5 mm'",
    ("rotate", "speed"): "e.g. 'speed 30 deg/s'",
    ("rotate", "by"): "e.g. 'by 90 deg'",
    ("wait", "for"): "e.g. 'for 0.5 s'",
}


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _stem(path: str) -> str:
    name = path.replace("\\", "/").rsplit("/", 1)[-1]
    return name[:-6] if name.endswith(".skill") else name


def compile_ast(file: ast.SkillFile) -> P.Program:
    """Check and compile a parsed file; raises SkillErrors with every problem found (and the
    warnings). The warnings of a file that compiles are `Program.warnings`."""
    compiler = Compiler(file)
    prog = compiler.program()
    warnings = lint(file)
    if prog is None:
        # an error says what is wrong there: a warning at the same place only adds noise
        # (`distance(bolt_hand, z) < -1 mm` is an error of arguments, not a guard to reword)
        errors_at = {(d.line, d.column) for d in compiler.diags}
        warnings = [w for w in warnings if (w.line, w.column) not in errors_at]
        raise SkillErrors(compiler.diags, file.source, warnings)
    return dataclasses.replace(prog, warnings=Diagnostics.of(warnings, file.source))

