"""Diagnostics: one error at a source position, rendered as `path:line:col: message` + caret."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Diagnostic:
    path: str
    line: int  # 1-based
    column: int  # 1-based
    message: str
    note: str = ""  # a second line, e.g. "expected a number or 'order'"

    def sort_key(self) -> tuple[int, int, str]:
        return (self.line, self.column, self.message)


def printable(text: str) -> str:
    """The line as shown under a message: one column per character, no control characters."""
    return "".join(c if c.isprintable() else " " for c in text)


def render(diag: Diagnostic, source: str | None) -> str:
    """`path:line:col: message`, then the source line and a caret under the column."""
    out = [f"{diag.path}:{diag.line}:{diag.column}: {diag.message}"]
    if source is not None:
        lines = source.split("\n")  # the parser counts lines by '\n' only
        if 1 <= diag.line <= len(lines):
            text = printable(lines[diag.line - 1])
            out.append("    " + text)
            out.append("    " + " " * max(diag.column - 1, 0) + "^")
    if diag.note:
        out.append("    " + diag.note)
    return "\n".join(out)


class SkillErrors(Exception):
    """Every diagnostic found in one .skill file, sorted by position."""

    def __init__(self, diagnostics: Iterable[Diagnostic], source: str | None = None):
        self.diagnostics: tuple[Diagnostic, ...] = tuple(
            sorted(diagnostics, key=Diagnostic.sort_key)
        )
        self.source = source
        super().__init__(self.render())

    def render(self) -> str:
        return "\n".join(render(d, self.source) for d in self.diagnostics)
