"""Inlining of sequences: every `do NAME` of a task replaced by that sequence's phases, in order.

Pure functions over the syntax tree. They never report: the compiler checks each `do` once,
where it is written, and these functions skip what it refuses (an undefined name, a `do` that
closes a cycle), so that inlining always ends, also in a file with errors.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

from skilllang.syntax import ast

SequenceTable = Mapping[str, ast.SequenceDecl]


@dataclass(frozen=True)
class Inlined:
    """One phase of a task after inlining, and the `do`s that brought it there (outermost
    first; empty for a phase written in the task itself)."""

    decl: ast.PhaseDecl
    via: tuple[ast.DoStep, ...] = ()


@dataclass(frozen=True)
class Cycle:
    """A `do` that closes a cycle, and the names around it (`a`, `b`, `a`)."""

    do: ast.DoStep
    names: tuple[str, ...]


def sequence_table(decls: Sequence[ast.SequenceDecl]) -> dict[str, ast.SequenceDecl]:
    """Sequences by name; of two with one name the first counts (the second is an error)."""
    table: dict[str, ast.SequenceDecl] = {}
    for decl in decls:
        table.setdefault(decl.name.text, decl)
    return table


def dos(steps: Sequence[ast.Step]) -> Iterator[ast.DoStep]:
    return (s for s in steps if isinstance(s, ast.DoStep))


def cycles(table: SequenceTable) -> list[Cycle]:
    """Every `do` that closes a cycle, each once: the back edges of one depth-first walk over
    the sequences in the order written. Without them the sequences form a DAG."""
    found: list[Cycle] = []
    done: set[str] = set()

    def visit(path: tuple[str, ...]) -> None:
        for do in dos(table[path[-1]].steps):
            target = do.name.text
            if target in path:
                found.append(Cycle(do, (*path[path.index(target):], target)))
            elif target in table and target not in done:
                visit((*path, target))
        done.add(path[-1])

    for name in table:
        if name not in done:
            visit((name,))
    return found


def inline(steps: Sequence[ast.Step], table: SequenceTable,
           skip: frozenset[ast.DoStep] = frozenset(),
           via: tuple[ast.DoStep, ...] = ()) -> Iterator[Inlined]:
    """The phases of `steps` with every `do` expanded, in order; a `terminate` is not a phase
    (a task keeps its own; one in a sequence is refused). `skip`: the `do`s that close a
    cycle; an undefined name is skipped too."""
    for step in steps:
        if isinstance(step, ast.PhaseDecl):
            yield Inlined(step, via)
        elif isinstance(step, ast.DoStep) and step not in skip and step.name.text in table:
            yield from inline(table[step.name.text].steps, table, skip, (*via, step))


def inlined_count(steps: Sequence[ast.Step], table: SequenceTable,
                  skip: frozenset[ast.DoStep] = frozenset(),
                  memo: dict[str, int] | None = None) -> int:
    """How many phases `inline` gives, counted without listing them: sequences doing
    sequences twice over grow exponentially, and the compiler refuses that before it
    allocates it."""
    memo = {} if memo is None else memo
    total = 0
    for step in steps:
        if isinstance(step, ast.PhaseDecl):
            total += 1
        elif isinstance(step, ast.DoStep) and step not in skip and step.name.text in table:
            name = step.name.text
            if name not in memo:
                memo[name] = inlined_count(table[name].steps, table, skip, memo)
            total += memo[name]
    return total
