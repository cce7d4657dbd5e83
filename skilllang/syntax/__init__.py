"""skilllang.syntax: parse .skill files into a typed AST (`parse`), and format it back (`fmt`)."""

from skilllang.syntax.diagnostics import Diagnostic, SkillErrors, render
from skilllang.syntax.parser import parse

__all__ = ["Diagnostic", "SkillErrors", "parse", "render"]
