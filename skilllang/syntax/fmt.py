"""The canonical layout of a .skill file: an AST pretty-printer that keeps the comments."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from skilllang.syntax import ast

LINE_LENGTH = 100
INDENT = 4


def quantity(q: ast.Quantity) -> str:
    return f"{q.text} {q.unit}" if q.unit else q.text


def signal(s: ast.Signal) -> str:
    if not s.args:
        return s.name.text
    return f"{s.name.text}({', '.join(a.text for a in s.args)})"


def cond(c: ast.Cond) -> str:
    match c:
        case ast.Timeout():
            return f"after {quantity(c.duration)}"
        case ast.Threshold():
            sig = f"|{signal(c.signal)}|" if c.absolute else signal(c.signal)
            return f"{sig} {c.op} {quantity(c.value)}"
        case ast.Impulse():
            sig = f"|{signal(c.signal)}|" if c.absolute else signal(c.signal)
            return f"impulse {sig} {c.op} {quantity(c.value)} within {quantity(c.window)}"
    raise TypeError(c)  # pragma: no cover


def label(name: ast.Ident | None) -> str:
    return f" as {name.text}" if name else ""


def guard(g: ast.Guard) -> str:
    if g.outcome == "done":
        return f"until {cond(g.cond)}{label(g.label)}"
    word = "fail" if isinstance(g.cond, ast.Timeout) else "fail if"
    return f"{word} {cond(g.cond)}{label(g.label)}"


def comma_pieces(items: Sequence[str]) -> list[str]:
    return [f"{s}," for s in items[:-1]] + list(items[-1:])


def wrap(head: str, pieces: Sequence[str], indent: int, cont: int) -> list[str]:
    """Greedy fill: `head piece piece ...` within LINE_LENGTH, continuing at column `cont`."""
    lines = [" " * indent + head]
    for piece in pieces:
        candidate = f"{lines[-1]} {piece}"
        if len(candidate) <= LINE_LENGTH or not lines[-1].strip():
            lines[-1] = candidate
        else:
            lines.append(" " * cont + piece)
    return lines


def phase_option(o: ast.PhaseOption) -> str:
    match o:
        case ast.Setting():
            return f"{o.key} {quantity(o.value)}"
        case ast.Desired():
            return f"{o.kind} {o.axis.text} = {quantity(o.value)}"
        case ast.Using():
            return "using " + ", ".join(c.text for c in o.controllers)
        case ast.By():
            offs = (f"{x.axis.text} {quantity(x.value)}" if x.axis else quantity(x.value)
                    for x in o.offsets)
            return "by " + ", ".join(offs)
        case ast.Regrasp():
            back = f" back {quantity(o.back)}" if o.back else ""
            return f"regrasp margin {quantity(o.margin)}{back}"
        case ast.Frame():
            return f"in {o.name.text}"
    raise TypeError(o)  # pragma: no cover


def learn_option(o: ast.LearnOption) -> str:
    value = o.value
    text = value if isinstance(value, str) else (
        quantity(value) if isinstance(value, ast.Quantity) else value.text)
    return {
        "rate": f"rate {text}",
        "halve_every": f"halve every {text} steps",
        "min": f"min {text}",
        "gamma": f"gamma {text}",
        "oscillation": f"oscillation rate {text}",
        "window": f"window {text}",
        "sign": f"sign {text}",
    }[o.key]


@dataclass
class Printer:
    """Emits chunks of lines, each anchored at a source line, and the comments between them."""

    source_lines: list[str]
    comments: list[ast.Comment]
    lines: list[str] = field(default_factory=list)
    last_chunk_end: int | None = None  # index in `lines` of the last line of the last chunk

    def is_trailing(self, c: ast.Comment) -> bool:
        text = self.source_lines[c.line - 1] if c.line <= len(self.source_lines) else ""
        return bool(text[: c.column - 1].strip())

    def flush(self, before_line: int | None, indent: int) -> None:
        while self.comments and (before_line is None or self.comments[0].line < before_line):
            c = self.comments.pop(0)
            if self.is_trailing(c) and self.last_chunk_end is not None:
                self.lines[self.last_chunk_end] += "  " + c.text
            else:
                self.lines.append(" " * indent + c.text)

    def chunk(self, anchor: ast.Span, lines: list[str]) -> None:
        indent = len(lines[0]) - len(lines[0].lstrip())
        self.flush(anchor.line, indent)
        self.lines.extend(lines)
        self.last_chunk_end = len(self.lines) - 1

    def blank(self) -> None:
        self.lines.append("")


def _item(p: Printer, item: ast.Item) -> None:
    match item:
        case ast.NameDecl():
            p.chunk(item.span, [f"{item.keyword} {item.name.text}"])
        case ast.InputDecl():
            head = (f"input {item.name.text}: {signal(item.signal)} in "
                    f"[{quantity(item.lo)}, {quantity(item.hi)}]")
            inline = [f"order {o.value.text}" for o in item.options if isinstance(o, ast.Order)]
            inline += [f"granularity {o.value.text}" for o in item.options
                       if isinstance(o, ast.Granularity)]
            p.chunk(item.span, wrap(head, inline, 0, 2 * INDENT))
            for o in item.options:
                if isinstance(o, ast.Knots):
                    p.chunk(o.span, wrap("knots", comma_pieces([quantity(q) for q in o.values]),
                                         INDENT, 2 * INDENT))
            for o in item.options:
                if isinstance(o, ast.Terms):
                    p.chunk(o.span, wrap("terms", comma_pieces([t.text for t in o.names]),
                                         INDENT, 2 * INDENT))
        case ast.OutputDecl():
            m = item.motion
            p.chunk(item.span, [f"output {item.name.text}: {m.kind.text}("
                                f"{', '.join(a.text for a in m.args)}) in {item.unit.text}"])
            if item.singletons:
                pieces = [f"{s.name.text} = {quantity(s.value) if s.value else '?'}"
                          for s in item.singletons]
                p.chunk(item.singletons[0].span,
                        wrap("singletons", comma_pieces(pieces), INDENT, 2 * INDENT))
        case ast.ControllerDecl():
            head = (f"controller {item.name.text}: {item.output.text} from "
                    + ", ".join(i.text for i in item.inputs))
            p.chunk(item.span, [head])
            for r in item.rules:
                conds = " AND ".join(f"{c.input.text} IS {c.term.text}" for c in r.conditions)
                text = f"IF {conds} THEN {r.output.text} {r.singleton.text}"
                p.chunk(r.span, wrap(text, [], INDENT, 2 * INDENT))
            if item.learn:
                lc = item.learn
                p.chunk(lc.span, wrap(f"learn rule {lc.kind.text}",
                                      [learn_option(o) for o in lc.options], INDENT, 2 * INDENT))
        case ast.TaskDecl():
            p.chunk(item.span, [f"task {item.name.text}"])
            for step in item.steps:
                if isinstance(step, ast.Terminate):
                    p.chunk(step.span, [" " * INDENT + f"terminate on {cond(step.cond)}"
                                        f"{label(step.label)}"])
                    continue
                head = step.kind.text + (f" {step.arm.text}" if step.arm else "")
                p.chunk(step.span, wrap(head, [phase_option(o) for o in step.options],
                                        INDENT, 2 * INDENT))
                for g in step.guards:
                    p.chunk(g.span, [" " * 2 * INDENT + guard(g)])
        case ast.CurriculumDecl():
            p.chunk(item.span, ["curriculum"])
            for s in item.stages:
                text = f"stage {s.name.text}: task {s.task.text}"
                if s.learn:
                    text += " learn " + ", ".join(c.text for c in s.learn)
                if s.repeat is not None:
                    text += f" repeat {s.repeat.text}"
                p.chunk(s.span, [" " * INDENT + text])


def format_skill(file: ast.SkillFile) -> str:
    """The file in canonical layout; parsing the result gives the same AST up to positions."""
    p = Printer(file.source.splitlines(), sorted(file.comments, key=lambda c: (c.line, c.column)))
    previous: ast.Item | None = None
    for item in file.items:
        if previous is not None and not (isinstance(previous, ast.NameDecl)
                                         and isinstance(item, ast.NameDecl)):
            p.blank()
        _item(p, item)
        previous = item
    p.flush(None, 0)
    return "\n".join(line.rstrip() for line in p.lines).strip("\n") + "\n"
