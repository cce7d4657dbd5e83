"""Diagnostics: an error or a warning at a source position, rendered as `path:line:col: message`
(`path:line:col: warning: message`) + the source line and a caret."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Diagnostic:
    path: str
    line: int  # 1-based
    column: int  # 1-based
    message: str
    note: str = ""  # a second line, e.g. "expected a number or 'order'"
    # a warning is legal but almost certainly a mistake: it never stops a compilation
    severity: Severity = "error"

    def sort_key(self) -> tuple[int, int, str]:
        return (self.line, self.column, self.message)

    def headline(self) -> str:
        """The first line: `path:line:col: message`, `path:line:col: warning: message`."""
        prefix = "warning: " if self.severity == "warning" else ""
        return f"{self.path}:{self.line}:{self.column}: {prefix}{self.message}"


def printable(text: str) -> str:
    """The line as shown under a message: one column per character, no control characters."""
    return "".join(c if c.isprintable() else " " for c in text)


def render(diag: Diagnostic, source: str | None) -> str:
    """The headline, then the source line and a caret under the column, then the note."""
    out = [diag.headline()]
    if source is not None:
        lines = source.split("\n")  # the parser counts lines by '\n' only
        if 1 <= diag.line <= len(lines):
            text = printable(lines[diag.line - 1])
            out.append("    " + text)
            out.append("    " + " " * max(diag.column - 1, 0) + "^")
    if diag.note:
        out.append("    " + diag.note)
    return "\n".join(out)


def render_all(diagnostics: Iterable[Diagnostic], source: str | None) -> str:
    """Every diagnostic rendered, sorted by position, one after the other."""
    return "\n".join(render(d, source) for d in sorted(diagnostics, key=Diagnostic.sort_key))


@dataclass(frozen=True)
class Diagnostics:
    """Diagnostics of one file (its warnings, say), sorted by position, with the file's text
    so that they render with their source lines."""

    items: tuple[Diagnostic, ...] = ()
    source: str | None = field(default=None, repr=False)

    @classmethod
    def of(cls, diagnostics: Iterable[Diagnostic], source: str | None = None) -> Diagnostics:
        return cls(tuple(sorted(diagnostics, key=Diagnostic.sort_key)), source)

    def __iter__(self) -> Iterator[Diagnostic]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)

    def render(self) -> str:
        return render_all(self.items, self.source)

    def headlines(self) -> list[str]:
        """One line each, `path:line:col: warning: message` (for JSON)."""
        return [d.headline() for d in self.items]


class SkillErrors(Exception):
    """Every error found in one .skill file, sorted by position; and the file's warnings,
    which are rendered with them (in position order) but are not errors."""

    def __init__(self, diagnostics: Iterable[Diagnostic], source: str | None = None,
                 warnings: Iterable[Diagnostic] = ()):
        self.diagnostics: tuple[Diagnostic, ...] = tuple(
            sorted(diagnostics, key=Diagnostic.sort_key)
        )
        self.warnings = Diagnostics.of(warnings, source)
        self.source = source
        super().__init__(self.render())

    def render(self) -> str:
        return render_all([*self.diagnostics, *self.warnings], self.source)
