"""skilllang.compile: check a .skill file and compile it to a Program (SI units)."""

from __future__ import annotations

import os
from pathlib import Path

from skilllang.compile.compiler import compile_ast, content_hash
from skilllang.compile.program import Program
from skilllang.syntax import parse
from skilllang.syntax.diagnostics import Diagnostic, SkillErrors
from skilllang.syntax.parser import decode

__all__ = ["Program", "SkillErrors", "compile_file", "compile_source", "content_hash",
           "read_source"]


def read_source(path: str | os.PathLike[str]) -> str:
    """The text of a skill file; an unreadable or non-UTF-8 file raises SkillErrors."""
    shown = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        reason = err.strerror or str(err)
        raise SkillErrors([Diagnostic(shown, 1, 1, f"cannot read the file: {reason}")]) from None
    return decode(data, shown)


def compile_source(text: str | bytes, path: str = "<string>") -> Program:
    """Parse and compile skill source; raises SkillErrors carrying every diagnostic."""
    return compile_ast(parse(text, path))


def compile_file(path: str | os.PathLike[str]) -> Program:
    """Read, parse and compile a .skill file; raises SkillErrors."""
    return compile_source(read_source(path), str(path))
