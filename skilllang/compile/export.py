"""`skilllang export`: learned vertices read back as IF-THEN rules in a new .skill file."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field

import numpy as np

from skilllang.compile.program import ControllerSpec, Program
from skilllang.compile.show import scale_of, term_names
from skilllang.fuzzy import vertices_from_rules
from skilllang.syntax import ast
from skilllang.syntax.fmt import format_skill

DECIMALS = 4  # new singletons are printed with this many decimals in the output's unit


@dataclass(frozen=True)
class ExportReport:
    text: str
    new_singletons: int
    # controller -> marginal vertices written as rules (`IF E IS <lo> ...`): the learned ones
    # that the copies of the exported core rules would miss by more than the tolerance
    marginal_rules: dict[str, int]
    # controller -> max |vertex the exported file compiles to - learned vertex|, output unit
    max_error: dict[str, float]


def name_vertex(value: float, singletons: dict[str, float], tolerance: float) -> str | None:
    """The singleton nearest `value` if within `tolerance` (source units), else None."""
    if not singletons:
        return None
    name, v = min(singletons.items(), key=lambda kv: (abs(kv[1] - value), kv[0]))
    return name if abs(v - value) <= tolerance else None


@dataclass
class Namer:
    """Names learned values of one output: a known singleton within tolerance, else a new one."""

    decl: ast.OutputDecl
    unit: str
    known: dict[str, float]  # singleton -> value in the output's unit (`?` ones left out)
    tolerance: float
    added: list[ast.Singleton] = field(default_factory=list)  # shared by its controllers

    def name(self, value: float) -> str:
        single = name_vertex(value, self.known, self.tolerance)
        if single is not None:
            return single
        single = self._fresh()
        text = f"{round(value, DECIMALS):.{DECIMALS}f}"
        self.known[single] = float(text)  # the value the exported file will compile to
        span = self.decl.span
        self.added.append(ast.Singleton(ast.Ident(single, span),
                                        ast.Quantity(float(text), text, self.unit, span), span))
        return single

    def _fresh(self) -> str:
        taken = {s.name.text for s in self.decl.singletons} | set(self.known)
        for n in itertools.count(1):
            name = f"{self.decl.name.text}_L{n}"
            if name not in taken:
                return name
        raise AssertionError  # pragma: no cover


def choose_singletons(spec: ControllerSpec, learned: np.ndarray, namer: Namer
                      ) -> dict[tuple[int, ...], str]:
    """Basis-index tuple -> singleton of every rule to export: each core vertex, then each
    marginal vertex that the copy of its exported core neighbour misses by the tolerance."""
    parts = spec.controller.partitions
    oscale = scale_of(spec.output.unit)
    chosen = {index: namer.name(float(learned[index]) / oscale)
              for index in itertools.product(*(p.core_range for p in parts))}
    # compared with the exported copy, not the learned core: the rounding adds up otherwise
    copies = vertices_from_rules({i: namer.known[s] for i, s in chosen.items()}, parts)
    core = spec.controller.core_mask()
    for index in itertools.product(*(range(p.n_basis) for p in parts)):
        value = float(learned[index]) / oscale
        if not core[index] and abs(value - copies[index]) > namer.tolerance:
            chosen[index] = namer.name(value)
    return chosen


def rule_of(spec: ControllerSpec, index: tuple[int, ...], singleton: str,
            span: ast.Span) -> ast.Rule:
    """The fully specified rule for one vertex; a virtual index is named as `show` names it."""
    names = [term_names(var, p) for var, p in zip(spec.inputs, spec.controller.partitions,
                                                  strict=True)]
    conds = tuple(ast.Condition(ast.Ident(var.name, span), ast.Ident(terms[i], span), span)
                  for var, terms, i in zip(spec.inputs, names, index, strict=True))
    return ast.Rule(conds, ast.Ident(spec.output.name, span), ast.Ident(singleton, span), span)


def export_skill(file: ast.SkillFile, program: Program, vertices: dict[str, np.ndarray],
                 tolerance: float = 0.5 * 10.0**-DECIMALS) -> ExportReport:
    """A new skill text whose rules carry `vertices` (SI, full shape) for every controller."""
    outputs = {it.name.text: it for it in file.of(ast.OutputDecl)}
    namers: dict[str, Namer] = {}
    new_rules: dict[str, tuple[ast.Rule, ...]] = {}
    marginal: dict[str, int] = {}
    error: dict[str, float] = {}
    for name, spec in program.controllers.items():
        if name not in vertices:
            continue
        learned = np.asarray(vertices[name], dtype=float)
        out = spec.output
        oscale = scale_of(out.unit)
        decl = next(it for it in file.of(ast.ControllerDecl) if it.name.text == name)
        # an unknown (`?`) singleton has no value to name a vertex by: `Back = ?` must not
        # read as 0, or a learned 0 would be exported as "move back"
        namer = namers.setdefault(out.name, Namer(
            outputs[out.name], out.unit,
            {k: v / oscale for k, v in out.singletons.items() if v is not None}, tolerance))
        chosen = choose_singletons(spec, learned, namer)
        new_rules[name] = tuple(rule_of(spec, index, chosen[index], decl.span)
                                for index in sorted(chosen))  # basis order, as show lists them
        mask = spec.controller.core_mask()
        marginal[name] = sum(1 for index in chosen if not mask[index])
        exported = vertices_from_rules({i: namer.known[s] for i, s in chosen.items()},
                                       spec.controller.partitions)
        error[name] = float(np.max(np.abs(exported - learned / oscale))) if learned.size else 0.0
    items: list[ast.Item] = []
    for it in file.items:
        if isinstance(it, ast.ControllerDecl) and it.name.text in new_rules:
            it = dataclasses.replace(it, rules=new_rules[it.name.text])
        items.append(it)
    used = {(r.output.text, r.singleton.text) for it in items
            if isinstance(it, ast.ControllerDecl) for r in it.rules}
    for k, it in enumerate(items):
        if isinstance(it, ast.OutputDecl):
            # unknown (`?`) singletons no rule uses any more are dropped; valued ones stay
            kept = tuple(s for s in it.singletons
                         if s.value is not None or (it.name.text, s.name.text) in used)
            added = namers[it.name.text].added if it.name.text in namers else []
            items[k] = dataclasses.replace(it, singletons=kept + tuple(added))
    text = format_skill(dataclasses.replace(file, items=tuple(items)))
    return ExportReport(text, sum(len(n.added) for n in namers.values()), marginal, error)
