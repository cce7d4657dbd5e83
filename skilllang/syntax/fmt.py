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
            held = f" for {quantity(c.held)}" if c.held is not None else ""
            return f"{sig} {c.op} {quantity(c.value)}{held}"
        case ast.Impulse() | ast.Mean():
            word = "impulse" if isinstance(c, ast.Impulse) else "mean"
            sig = f"|{signal(c.signal)}|" if c.absolute else signal(c.signal)
            return f"{word} {sig} {c.op} {quantity(c.value)} within {quantity(c.window)}"
        case ast.AllOf():
            return " and ".join(cond(part) for part in c.conds)
    raise TypeError(c)  # pragma: no cover


def label(name: ast.Ident | None) -> str:
    return f" as {name.text}" if name else ""


def guard_lines(g: ast.Guard | ast.Terminate, indent: int) -> list[str]:
    """A guard (or a task's terminate) on one line; one with `and` parts filled within
    LINE_LENGTH, continuing one level deeper."""
    if isinstance(g, ast.Terminate):
        word = "terminate on"
    elif g.outcome == "done":
        word = "until"
    else:
        word = "fail" if isinstance(g.cond, ast.Timeout) else "fail if"
    if not isinstance(g.cond, ast.AllOf):
        return [" " * indent + f"{word} {cond(g.cond)}{label(g.label)}"]
    first, *rest = g.cond.conds
    pieces = [f"and {cond(c)}" for c in rest]
    pieces[-1] += label(g.label)  # the label stays with the last part
    return wrap(f"{word} {cond(first)}", pieces, indent, indent + INDENT)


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
        "bound": f"bound {text}",
        "leak": f"leak {text}",
        "leak_per": f"per {text}",
        "deadzone": f"deadzone {text}",
    }[o.key]


@dataclass(frozen=True)
class Piece:
    """A stretch of source one printed segment was made from: `(line, column)` to `end_line`."""

    line: int
    column: int
    end_line: int
    segment: int  # index into the item's segments
    first: bool  # the piece the segment's text starts with (its head, not an inline option)


@dataclass
class Segment:
    """Printed lines plus the comments that go before them, at their end, and after them."""

    lines: list[str]
    before: list[ast.Comment] = field(default_factory=list)
    trailing: list[ast.Comment] = field(default_factory=list)
    after: list[ast.Comment] = field(default_factory=list)

    @property
    def indent(self) -> int:
        return len(self.lines[0]) - len(self.lines[0].lstrip())


@dataclass
class Block:
    """One item in canonical layout: its segments in print order and the source they came from."""

    segments: list[Segment] = field(default_factory=list)
    pieces: list[Piece] = field(default_factory=list)
    tail: list[tuple[ast.Comment, int]] = field(default_factory=list)  # (comment, indent)

    def add(self, lines: list[str], *spans: tuple[int, int, int]) -> None:
        """A segment printed from the source stretches `spans` (line, column, end line)."""
        for k, (line, column, end_line) in enumerate(spans):
            self.pieces.append(Piece(line, column, end_line, len(self.segments), k == 0))
        self.segments.append(Segment(lines))


def _at(span: ast.Span, end_line: int | None = None) -> tuple[int, int, int]:
    return (span.line, span.column, span.end_line if end_line is None else end_line)


def _step(b: Block, step: ast.Step) -> None:
    """One step of a task or sequence: a subtask with its guards, a `do` or a terminate."""
    match step:
        case ast.Terminate():
            b.add(guard_lines(step, INDENT), _at(step.span))
        case ast.DoStep():
            b.add([" " * INDENT + f"do {step.name.text}"], _at(step.span))
        case ast.PhaseDecl():
            head = step.kind.text + (f" {step.arm.text}" if step.arm else "")
            end = max(x.span.end_line for x in (step.kind, step.arm, *step.options) if x)
            b.add(wrap(head, [phase_option(o) for o in step.options], INDENT, 2 * INDENT),
                  _at(step.span, end))
            for g in step.guards:
                b.add(guard_lines(g, 2 * INDENT), _at(g.span))


def _block(item: ast.Item) -> Block:
    b = Block()
    match item:
        case ast.NameDecl():
            b.add([f"{item.keyword} {item.name.text}"], _at(item.span))
        case ast.InputDecl():
            head = (f"input {item.name.text}: {signal(item.signal)} in "
                    f"[{quantity(item.lo)}, {quantity(item.hi)}]")
            inline = [o for o in item.options if isinstance(o, ast.Order)]
            inline += [o for o in item.options if isinstance(o, ast.Granularity)]
            b.add(wrap(head, [f"{'order' if isinstance(o, ast.Order) else 'granularity'} "
                              f"{o.value.text}" for o in inline], 0, 2 * INDENT),
                  _at(item.span, item.hi.span.end_line), *(_at(o.span) for o in inline))
            for o in item.options:
                if isinstance(o, ast.Knots):
                    b.add(wrap("knots", comma_pieces([quantity(q) for q in o.values]),
                               INDENT, 2 * INDENT), _at(o.span))
            for o in item.options:
                if isinstance(o, ast.Terms):
                    b.add(wrap("terms", comma_pieces([t.text for t in o.names]),
                               INDENT, 2 * INDENT), _at(o.span))
        case ast.OutputDecl():
            m = item.motion
            b.add([f"output {item.name.text}: {m.kind.text}("
                   f"{', '.join(a.text for a in m.args)}) in {item.unit.text}"],
                  _at(item.span, item.unit.span.end_line))
            if item.singletons:
                pieces = [f"{s.name.text} = {quantity(s.value) if s.value else '?'}"
                          for s in item.singletons]
                b.add(wrap("singletons", comma_pieces(pieces), INDENT, 2 * INDENT),
                      _at(item.singletons[0].span, item.singletons[-1].span.end_line))
        case ast.ControllerDecl():
            head = f"controller {item.name.text}: {item.output.text} from"
            b.add(wrap(head, comma_pieces([i.text for i in item.inputs]), 0, 2 * INDENT),
                  _at(item.span, max(i.span.end_line for i in item.inputs)))
            for r in item.rules:
                conds = " AND ".join(f"{c.input.text} IS {c.term.text}" for c in r.conditions)
                text = f"IF {conds} THEN {r.output.text} {r.singleton.text}"
                b.add(wrap(text, [], INDENT, 2 * INDENT), _at(r.span))
            if item.learn:
                lc = item.learn
                pieces: list[str] = []
                for o in lc.options:  # `leak S per E` is one piece: no line break inside it
                    if o.key == "leak_per" and pieces:
                        pieces[-1] += " " + learn_option(o)
                    else:
                        pieces.append(learn_option(o))
                b.add(wrap(f"learn rule {lc.kind.text}", pieces, INDENT, 2 * INDENT),
                      _at(lc.span))
        case ast.TaskDecl() | ast.SequenceDecl():
            word = "task" if isinstance(item, ast.TaskDecl) else "sequence"
            b.add([f"{word} {item.name.text}"], _at(item.span, item.name.span.end_line))
            for step in item.steps:
                _step(b, step)
        case ast.CurriculumDecl():
            b.add(["curriculum"], _at(item.span, item.span.line))
            for s in item.stages:
                pieces = comma_pieces([c.text for c in s.learn])
                if pieces:
                    pieces[0] = f"learn {pieces[0]}"
                if s.repeat is not None:
                    settle = " until settled" if s.settle is not None else ""
                    pieces.append(f"repeat {s.repeat.text}{settle}")
                b.add(wrap(f"stage {s.name.text}: task {s.task.text}", pieces, INDENT,
                           2 * INDENT), _at(s.span))
    b.pieces.sort(key=lambda p: (p.line, p.column))
    return b


def _attach(source: str, blocks: list[Block], comments: list[ast.Comment]) -> None:
    """Give every comment to a segment of a block, or to the end of a block (`tail`).

    Lines are counted at newlines only, as the parser counts them. A comment at the end of a line
    goes to the end of the construct it follows; one on its own line inside a construct (a
    wrapped list) goes after that construct, and one between two constructs of an item goes
    before the second. Between two items, an own-line comment stays with the item above when
    it is indented with no blank line before it, or when a blank line follows it before the next
    item; otherwise it heads the next item.
    """
    source_lines = source.split("\n")

    def text_of(line: int) -> str:
        return source_lines[line - 1] if 0 < line <= len(source_lines) else ""

    def blank_between(lo: int, hi: int) -> bool:  # a blank line strictly between lines lo, hi
        return any(not text_of(n).strip() for n in range(lo + 1, hi))

    pieces = [(p, k) for k, b in enumerate(blocks) for p in b.pieces]
    pieces.sort(key=lambda pk: (pk[0].line, pk[0].column))
    gaps: dict[tuple[int | None, int | None], list[ast.Comment]] = {}
    for c in comments:
        if text_of(c.line)[: c.column - 1].strip():  # at the end of a line
            before = [pk for pk in pieces if (pk[0].line, pk[0].column) < (c.line, c.column)]
            if before:
                p, k = before[-1]
                blocks[k].segments[p.segment].trailing.append(c)
                continue
        inside = [pk for pk in pieces if pk[0].line < c.line < pk[0].end_line]
        if inside:
            p, k = inside[-1]
            blocks[k].segments[p.segment].after.append(c)
            continue
        nxt = next((pk for pk in pieces if pk[0].line > c.line), None)
        prv = next((pk for pk in reversed(pieces) if pk[0].end_line < c.line), None)
        if nxt and prv and nxt[1] == prv[1]:
            p, k = nxt
            seg = blocks[k].segments[p.segment]
            (seg.before if p.first else seg.after).append(c)
            continue
        gaps.setdefault((prv[1] if prv else None, nxt[1] if nxt else None), []).append(c)
    for (above, below), group in gaps.items():
        if above is None:
            if below is not None:
                blocks[below].segments[0].before.extend(group)
            continue
        end = max(p.end_line for p in blocks[above].pieces)
        start = min(p.line for p in blocks[below].pieces) if below is not None else None
        keep = 0  # how many of the group stay with the block above
        for n, c in enumerate(group, start=1):
            indented = c.column > 1 and not blank_between(end, c.line)
            if indented or start is None or blank_between(c.line, start):
                keep = n
        last = blocks[above].segments[-1].indent or INDENT
        blocks[above].tail.extend((c, last if c.column > 1 else 0) for c in group[:keep])
        if below is not None:
            blocks[below].segments[0].before.extend(group[keep:])


def _emit(block: Block, out: list[str]) -> None:
    segments = block.segments
    for n, seg in enumerate(segments):
        out.extend(" " * seg.indent + c.text for c in seg.before)
        out.extend(seg.lines[:-1])
        out.append("  ".join([seg.lines[-1], *(c.text for c in seg.trailing)]))
        # after the last segment is the end of the item: where an indented comment below it goes
        indent = segments[n + 1].indent if n + 1 < len(segments) else seg.indent or INDENT
        out.extend(" " * indent + c.text for c in seg.after)
    out.extend(" " * indent + c.text for c, indent in block.tail)


def format_skill(file: ast.SkillFile) -> str:
    """The file in canonical layout; parsing the result gives the same AST up to positions."""
    comments = sorted(file.comments, key=lambda c: (c.line, c.column))
    if not file.items:
        return "\n".join(c.text for c in comments).strip("\n") + "\n"
    blocks = [_block(item) for item in file.items]
    _attach(file.source, blocks, comments)
    lines: list[str] = []
    previous: ast.Item | None = None
    for item, block in zip(file.items, blocks, strict=True):
        if previous is not None and not (isinstance(previous, ast.NameDecl)
                                         and isinstance(item, ast.NameDecl)):
            lines.append("")
        _emit(block, lines)
        previous = item
    return "\n".join(line.rstrip() for line in lines).strip("\n") + "\n"
