"""`skilllang export`: learned vertices read back as IF-THEN rules in a new .skill file."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from skilllang.compile.program import ControllerSpec, Program
from skilllang.compile.show import scale_of
from skilllang.syntax import ast
from skilllang.syntax.fmt import format_skill

DECIMALS = 4  # new singletons are printed with this many decimals in the output's unit


@dataclass(frozen=True)
class ExportReport:
    text: str
    new_singletons: int
    marginal_loss: dict[str, float]  # controller -> max |learned - regenerated| marginal (SI)


def name_vertex(value: float, singletons: dict[str, float], tolerance: float) -> str | None:
    """The singleton nearest `value` if within `tolerance` (source units), else None."""
    if not singletons:
        return None
    name, v = min(singletons.items(), key=lambda kv: (abs(kv[1] - value), kv[0]))
    return name if abs(v - value) <= tolerance else None


def _ident(text: str, span: ast.Span) -> ast.Ident:
    return ast.Ident(text, span)


def _fresh(prefix: str, taken: set[str]) -> str:
    for n in itertools.count(1):
        name = f"{prefix}_L{n}"
        if name not in taken:
            taken.add(name)
            return name
    raise AssertionError  # pragma: no cover


def _regenerated_marginal_loss(spec: ControllerSpec, learned: np.ndarray) -> float:
    from skilllang.fuzzy import expand_marginal

    mask = spec.controller.core_mask()
    core_shape = tuple(p.n_core for p in spec.controller.partitions)
    core = learned[mask].reshape(core_shape)
    regenerated = expand_marginal(core, spec.controller.partitions)
    return float(np.max(np.abs(regenerated - learned))) if learned.size else 0.0


def export_skill(file: ast.SkillFile, program: Program, vertices: dict[str, np.ndarray],
                 tolerance: float = 0.5 * 10.0**-DECIMALS) -> ExportReport:
    """A new skill text whose rules carry `vertices` (SI, full shape) for every controller."""
    outputs = {it.name.text: it for it in file.items if isinstance(it, ast.OutputDecl)}
    new_singletons: dict[str, list[ast.Singleton]] = {}
    new_rules: dict[str, tuple[ast.Rule, ...]] = {}
    loss: dict[str, float] = {}
    for name, spec in program.controllers.items():
        if name not in vertices:
            continue
        learned = np.asarray(vertices[name], dtype=float)
        out = spec.output
        oscale = scale_of(out.unit)
        decl = next(it for it in file.items
                    if isinstance(it, ast.ControllerDecl) and it.name.text == name)
        odecl = outputs[out.name]
        # an unknown (`?`) singleton has no value to name a vertex by: `Back = ?` must not
        # read as 0, or a learned 0 would be exported as "move back"
        known = {k: v / oscale for k, v in out.singletons.items() if v is not None}
        added = new_singletons.setdefault(out.name, [])
        known.update({s.name.text: float(s.value.text) for s in added if s.value})
        taken = set(known)
        span = decl.span
        rules = []
        parts = spec.controller.partitions
        for core_index in itertools.product(*(range(p.n_core) for p in parts)):
            full = tuple(i + p.n_virtual for i, p in zip(core_index, parts, strict=True))
            value = float(learned[full]) / oscale
            single = name_vertex(value, known, tolerance)
            if single is None:
                single = _fresh(out.name, taken)
                text = f"{round(value, DECIMALS):.{DECIMALS}f}"
                known[single] = float(text)
                added.append(ast.Singleton(_ident(single, odecl.span),
                                           ast.Quantity(float(text), text, out.unit, odecl.span),
                                           odecl.span))
            conds = tuple(ast.Condition(_ident(var.name, span), _ident(var.terms[i], span), span)
                          for var, i in zip(spec.inputs, core_index, strict=True))
            rules.append(ast.Rule(conds, _ident(out.name, span), _ident(single, span), span))
        new_rules[name] = tuple(rules)
        loss[name] = _regenerated_marginal_loss(spec, learned)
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
            items[k] = dataclasses.replace(
                it, singletons=kept + tuple(new_singletons.get(it.name.text, ())))
    text = format_skill(dataclasses.replace(file, items=tuple(items)))
    return ExportReport(text, sum(len(v) for v in new_singletons.values()), loss)
