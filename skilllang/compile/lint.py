"""Warnings: what a skill declares that is legal but almost certainly a mistake, because it can
never run, act, learn or be read.

Pure functions over the syntax tree, so that a file with errors gets its warnings too, and
what a skill compiles to never depends on them. Something counts as used when what uses it
runs: a sequence is used when a task does it (directly or through other sequences; one done
only by sequences no task does is unused too, and its warning names them), a controller when
a subtask of a task (or of a sequence a task does) names it in `using`; every task counts,
one that never runs too: that task gets the one warning, not what only it uses. Variables
count as used when any controller names them: an idle controller gets its own warning, not
one per variable. Each name is warned about at its first declaration (a second is an error).
A guard condition that holds always or never whatever the cell does (`|force| < -2 N`) is
warned about where it is written, and so is a subtask that only an `until` guard could end well
but that has none (`approach` with no `until`, in a task with no `terminate on`); a rule b with
no `gamma` (it is rule a) and a curriculum with no stages, where they are written.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

from skilllang.compile.inline import SequenceTable, dos, sequence_table
from skilllang.compile.program import NON_LEARNING_PHASES
from skilllang.syntax import ast
from skilllang.syntax.diagnostics import Diagnostic
from skilllang.syntax.fmt import quantity, signal


@dataclass(frozen=True)
class Reach:
    """What running some steps reaches: the sequences their `do`s bring in (through other
    sequences too) and every subtask among the steps and those sequences, each once."""

    sequences: frozenset[str]
    phases: tuple[ast.PhaseDecl, ...]


def reach(steps: Sequence[ast.Step], table: SequenceTable) -> Reach:
    """A walk over `do`s that ends in a file with cycles or undefined names too."""
    seen: dict[str, None] = {}
    phases: list[ast.PhaseDecl] = [s for s in steps if isinstance(s, ast.PhaseDecl)]
    todo = [d.name.text for d in dos(steps)]
    while todo:
        name = todo.pop()
        if name in seen or name not in table:
            continue
        seen[name] = None
        body = table[name].steps
        phases += [s for s in body if isinstance(s, ast.PhaseDecl)]
        todo += [d.name.text for d in dos(body)]
    return Reach(frozenset(seen), tuple(phases))


def meant(names: set[str], declared: Sequence[str]) -> set[str]:
    """`names` and, for each that names no controller, the one it is a slip for: a misspelt
    `using ZCtrl` is an error suggesting ZCtl (cutoff as the compiler's did_you_mean), so ZCtl
    is not warned about as unused as well."""
    return names | {close[0] for n in names - set(declared)
                    if (close := difflib.get_close_matches(n, declared, n=1, cutoff=0.7))}


def using(phases: Iterable[ast.PhaseDecl]) -> set[str]:
    """The controllers these subtasks activate."""
    return {c.text for p in phases for o in p.options if isinstance(o, ast.Using)
            for c in o.controllers}


def first(decls: Iterable[ast.InputDecl | ast.OutputDecl | ast.ControllerDecl | ast.TaskDecl
                          | ast.SequenceDecl]) -> dict[str, ast.Ident]:
    """The name of each first declaration, by name (a second is an error of its own)."""
    names: dict[str, ast.Ident] = {}
    for d in decls:
        names.setdefault(d.name.text, d.name)
    return names


def listing(kind: str, names: Sequence[str]) -> str:
    """`sequence a` or `sequences a, b`."""
    return f"{kind}{'s' if len(names) > 1 else ''} {', '.join(names)}"


@dataclass
class Linter:
    """The warnings of one file; `found` collects them."""

    file: ast.SkillFile
    found: list[Diagnostic]

    def warn(self, at: ast.Ident, message: str, note: str = "") -> None:
        self.warn_at(at.span, message, note)

    def warn_at(self, span: ast.Span, message: str, note: str = "") -> None:
        self.found.append(Diagnostic(self.file.path, span.line, span.column, message, note,
                                     "warning"))

    def sequences(self, seqs: Sequence[ast.SequenceDecl], table: SequenceTable,
                  live: frozenset[str]) -> None:
        """A sequence no task does, directly or through other sequences."""
        for name, ident in first(seqs).items():
            if name in live:
                continue
            doers = sorted({s.name.text for s in seqs
                            if any(d.name.text == name for d in dos(s.steps))} - {name})
            note = (f"only {listing('sequence', doers)} {'does' if len(doers) == 1 else 'do'} "
                    f"it, and no task does {'that' if len(doers) == 1 else 'those'}"
                    if doers else f"no task does it: write 'do {name}' where its subtasks go, "
                    "or remove it")
            self.warn(ident, f"sequence {name} is never done", note)

    def controllers(self, ctls: Sequence[ast.ControllerDecl], active: set[str],
                    table: SequenceTable) -> None:
        """A controller no subtask of a task activates: it can never act or learn. One with
        neither rules nor a learn clause: every vertex stays 0, so it never acts."""
        firsts = {c.name.text: c for c in reversed(ctls)}
        for name, ident in first(ctls).items():
            if name in active:
                if not firsts[name].rules and firsts[name].learn is None:
                    self.warn(ident, f"controller {name} has no rules and does not learn, so "
                              "its output is always 0", "write its IF ... THEN rules, or a "
                              "'learn' clause for it to learn them")
                continue
            idle = sorted(n for n, s in table.items()
                          if name in using(p for p in s.steps if isinstance(p, ast.PhaseDecl)))
            note = (f"only {listing('sequence', idle)} {'uses' if len(idle) == 1 else 'use'} "
                    "it, and no task does " + ("that" if len(idle) == 1 else "those")
                    if idle else f"it can never act or learn: add 'using {name}' to a subtask, "
                    "or remove it")
            self.warn(ident, f"controller {name} is active in no subtask of any task", note)

    def variables(self, ins: Sequence[ast.InputDecl], outs: Sequence[ast.OutputDecl],
                  ctls: Sequence[ast.ControllerDecl]) -> None:
        """An input no controller reads, an output no controller drives."""
        read = {i.text for c in ctls for i in c.inputs}
        driven = {c.output.text for c in ctls}
        for name, ident in first(ins).items():
            if name not in read:
                self.warn(ident, f"input {name} is read by no controller",
                          "name it after 'from' in a controller, or remove it")
        for name, ident in first(outs).items():
            if name not in driven:
                self.warn(ident, f"output {name} is driven by no controller",
                          f"write 'controller NAME: {name} from ...', or remove it")

    def tasks(self, tasks: Sequence[ast.TaskDecl], main: str | None,
              stages: Sequence[ast.StageDecl]) -> None:
        """A task that is not main and that no stage practises: nothing can run it."""
        names = first(tasks)
        if main not in names:
            # no main task, or a main that names no task (a slip, a sequence), is an error
            # that asks for one: which task was meant is not known, so none is "not main"
            return
        practised = {s.task.text for s in stages}
        for name, ident in names.items():
            if name != main and name not in practised:
                self.warn(ident, f"task {name} never runs: it is not main and no stage "
                          "practises it",
                          "name it in 'main' or in a stage, or make it a sequence that a "
                          "task does")

    def guards(self, conds: Iterable[ast.Cond]) -> None:
        """A comparison that holds always or never, whatever the cell does."""
        for cond in conds:
            parts = cond.conds if isinstance(cond, ast.AllOf) else (cond,)
            for part in parts:
                if not isinstance(part, ast.Threshold | ast.Mean):
                    continue  # the mean of a value never negative is never negative either
                truth = constant_truth(part)
                if truth is False:
                    self.warn_at(part.span, f"{written(part)} never holds, so this guard never "
                                 "fires", "the value is never negative: check the sign and "
                                 "the comparison")
                elif truth is True:
                    self.warn_at(part.span, f"{written(part)} always holds, so "
                                 + ("it adds nothing to this guard" if len(parts) > 1 else
                                    "this guard fires as soon as its window is full"
                                    if isinstance(part, ast.Mean) else
                                    "this guard fires as soon as its 'for' has passed"
                                    if part.held is not None else "this guard fires at once"),
                                 "the value is never negative: check the sign and the comparison")

    def stages(self, stages: Sequence[ast.StageDecl], tasks: dict[str, ast.TaskDecl],
               table: SequenceTable, active: set[str],
               learns: dict[str, ast.LearnClause], declared: Sequence[str]) -> None:
        """A stage learning a controller its task never activates where controllers learn:
        the stage teaches it nothing (and may still halve its rate). A stage that repeats
        until settled and learns nothing: nothing lowers its error."""
        for stage in stages:
            if stage.settle is not None and not stage.learn:
                self.warn_at(stage.settle, f"stage {stage.name.text} repeats until settled but "
                          "learns no controller", "nothing learns to lower its force error: "
                          "name the controllers with 'learn', or give a plain 'repeat N'")
            task = tasks.get(stage.task.text)
            if task is None:
                continue  # an undefined task is an error of its own
            phases = reach(task.steps, table).phases
            learning = meant(using(p for p in phases if p.kind.text not in NON_LEARNING_PHASES),
                             declared)
            acting = meant(using(phases), declared)
            seen: set[str] = set()  # a name listed twice is an error of its own
            for c in stage.learn:
                # one active in no task at all has a warning of its own, one that cannot learn
                # an error
                if (c.text in seen or c.text not in active or c.text not in learns
                        or c.text in learning):
                    continue
                seen.add(c.text)
                where = ("activates it only in " + ", ".join(sorted(
                    NON_LEARNING_PHASES)) + ", where no controller learns"
                    if c.text in acting else "never activates it")
                halves = any(o.key == "halve_every" for o in learns[c.text].options)
                self.warn(c, f"stage {stage.name.text} learns {c.text}, but task "
                          f"{task.name.text} {where}", "so this stage teaches it nothing"
                          + (", yet counts toward halving its rate" if halves else ""))

    def endless(self, tasks: Sequence[ast.TaskDecl], table: SequenceTable) -> None:
        """A subtask that only an `until` guard (or the task's `terminate on`) can end well:
        without one it runs on until a fail guard, its time-out or the cell's safety limit
        ends the run. Warned about where it is written, when no task that runs it has a
        terminate guard."""
        ended: dict[ast.PhaseDecl, bool] = {}  # phase -> some task running it can terminate
        for task in tasks:
            terminates = any(isinstance(s, ast.Terminate) for s in task.steps)
            for phase in reach(task.steps, table).phases:
                ended[phase] = ended.get(phase, False) or terminates
        for phase, terminates in ended.items():
            kind = phase.kind.text
            timed = any(isinstance(o, ast.Setting) and o.key == "for" for o in phase.options)
            if (terminates or kind not in UNTIL_ENDS or (kind == "hold" and timed)
                    or any(g.outcome == "done" for g in phase.guards)):
                continue
            arm = phase.arm.text if phase.arm is not None and phase.arm.text != "both" else (
                "bolt_hand")
            self.warn(phase.kind, f"{kind} has no 'until' guard, so it can only end by failing",
                      UNTIL_ENDS[kind].format(arm=arm))

    def learning(self, ctls: Sequence[ast.ControllerDecl]) -> None:
        """A rule b without its anti-drift gain: gamma 0 (the default) is rule a."""
        for c in ctls:
            if c.learn is None or c.learn.kind.text != "b":
                continue
            gamma = next((o.value for o in c.learn.options if o.key == "gamma"), None)
            if gamma is None or (isinstance(gamma, ast.Quantity) and gamma.value == 0):
                self.warn(c.learn.kind, f"controller {c.name.text} learns by rule b with no "
                          "anti-drift gain, which is rule a",
                          "give it 'gamma', e.g. 'gamma 0.2 N/mm^3', or write 'rule a'")

    def curricula(self, curricula: Sequence[ast.CurriculumDecl]) -> None:
        """A curriculum with no stages: it practises nothing before the main task."""
        for cur in curricula:
            if not cur.stages:
                self.warn_at(cur.span, "curriculum has no stages, so the run practises the main "
                             "task only", "add 'stage NAME: task T learn C repeat N' lines, or "
                             "remove it")


# The subtasks that end well only when an `until` guard fires, with what to write.
UNTIL_ENDS: dict[str, str] = {
    "approach": "it goes on until the contact is too hard: add e.g. 'until force({arm}, z) "
                "< -2 N as contact'",
    "spiral_search": "it fails when the spiral passes its radius: add e.g. 'until "
                     "force({arm}, z) > -1 N as in_hole'",
    "notch_find": "it turns until the wrist's limit: add e.g. 'until impulse force({arm}, z) "
                  "> 1.5 N within 0.1 s as notch'",
    "screw_in": "it fails at its time-out: add e.g. 'until |rotation({arm})| > 720 deg', or "
                "'terminate on ...' to the task",
    "hold": "without 'for' it fails at the 60 s time-out: add 'for 2 s' or an 'until' guard",
}


# signals that are never below zero, whatever the cell does
NONNEGATIVE_SIGNALS = frozenset({"travel", "time", "distance"})


def constant_truth(cond: ast.Threshold | ast.Mean) -> bool | None:
    """True if `cond` holds whatever the signal, False if it never does, else None: a value
    that is never negative (`|signal|`, travel, time, distance) against a bound at or below
    zero. The unit cannot change the sign: no unit of the language has an offset."""
    if not (cond.absolute or cond.signal.name.text in NONNEGATIVE_SIGNALS):
        return None
    v = cond.value.value
    if cond.op in ("<", "<="):
        return False if v < 0 or (v == 0 and cond.op == "<") else None
    return True if v < 0 or (v == 0 and cond.op == ">=") else None


def written(cond: ast.Threshold | ast.Mean) -> str:
    """The condition as written, without its `for` or window: `|force(bolt_hand, x)| < -2 N`,
    `mean travel(bolt_hand) < -1 mm`."""
    text = signal(cond.signal)
    word = "mean " if isinstance(cond, ast.Mean) else ""
    return (f"{word}{'|' + text + '|' if cond.absolute else text} {cond.op} "
            f"{quantity(cond.value)}")


def conditions(steps: Iterable[ast.Step]) -> Iterator[ast.Cond]:
    """Every guard condition of these steps: the subtasks' guards and the terminate guards."""
    for step in steps:
        if isinstance(step, ast.PhaseDecl):
            yield from (g.cond for g in step.guards)
        elif isinstance(step, ast.Terminate):
            yield step.cond


def lint(file: ast.SkillFile) -> list[Diagnostic]:
    """Every warning of a parsed file, in no particular order."""
    ins, outs = file.of(ast.InputDecl), file.of(ast.OutputDecl)
    ctls, tasks = file.of(ast.ControllerDecl), file.of(ast.TaskDecl)
    seqs = file.of(ast.SequenceDecl)
    stages = [s for it in file.of(ast.CurriculumDecl) for s in it.stages]
    mains = [it for it in file.of(ast.NameDecl) if it.keyword == "main"]
    table = sequence_table(seqs)
    reached = [reach(t.steps, table) for t in tasks]
    live = frozenset().union(*(r.sequences for r in reached))
    declared = [c.name.text for c in ctls]
    active = meant(using(p for r in reached for p in r.phases), declared)
    main = mains[0].name.text if mains else (
        tasks[0].name.text if len({t.name.text for t in tasks}) == 1 else None)
    linter = Linter(file, [])
    linter.sequences(seqs, table, live)
    linter.controllers(ctls, active, table)
    linter.variables(ins, outs, ctls)
    linter.tasks(tasks, main, stages)
    by_name: dict[str, ast.TaskDecl] = {}
    for t in tasks:
        by_name.setdefault(t.name.text, t)
    firsts = {c.name.text: c for c in reversed(ctls)}  # the first declaration of each name
    learns = {n: c.learn for n, c in firsts.items() if c.learn is not None}
    linter.stages(stages, by_name, table, active, learns, declared)
    linter.guards(c for body in (*tasks, *seqs) for c in conditions(body.steps))
    linter.endless(tasks, table)
    linter.learning(ctls)
    linter.curricula(file.of(ast.CurriculumDecl))
    return linter.found
