"""`skilllang show`: a compiled program as text: controllers (terms, rule table, vertices),
then each task's phases, grouped under the `do` that inlined them."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from skilllang.compile.names import virtual_term_names
from skilllang.compile.program import ControllerSpec, InputVar, Phase, Program, Via
from skilllang.compile.units import parse_unit
from skilllang.fuzzy import LearningRule, Partition


def num(v: float) -> str:
    """Short, stable number text for tables (4 significant digits, no '-0')."""
    text = f"{v:.4g}"
    return "0" if text in ("-0", "0") else text


def scale_of(unit: str) -> float:
    return parse_unit(unit).scale if unit else 1.0


def term_names(var: InputVar, part: Partition) -> list[str]:
    """Names of all basis functions of an input, indexed by basis: virtual, core, virtual."""
    lo, hi = virtual_term_names(part.n_virtual)
    return [*lo, *var.terms, *hi]


def singleton_of(spec: ControllerSpec, index: tuple[int, ...], value: float) -> str:
    """The singleton a rule gives this vertex, or the known singleton equal to it, or ''."""
    if index in spec.rule_singletons:
        return spec.rule_singletons[index]
    for name, v in spec.output.singletons.items():
        if v is not None and abs(v - value) <= 1e-12 * max(1.0, abs(value)):
            return name
    return ""


def marginal_source(parts: tuple[Partition, ...], index: tuple[int, ...]) -> tuple[int, ...]:
    """The core vertex a marginal vertex copies: each index clamped into the core range."""
    return tuple(min(max(i, p.core_range.start), p.core_range.stop - 1)
                 for i, p in zip(index, parts, strict=True))


def describe_learning(r: LearningRule, unit: str, rotate: bool) -> str:
    """The learning clause in the units of the skill, with the options of its rule only."""
    oscale = scale_of(unit)
    per = f"{unit}/(N*m)" if rotate else f"{unit}/N"
    parts = [f"rule {r.kind}", f"rate {num(r.rate / oscale)} {per}"]
    if r.rate_min:
        parts.append(f"min {num(r.rate_min / oscale)} {per}")
    if r.halve_every:
        parts.append(f"halve every {r.halve_every} steps")
    if r.kind == "b":
        # gamma is stored in SI (error per m^3 of drift); the language writes it per mm^3
        parts.append(f"gamma {num(r.gamma * 1e-9)} {'N*m' if rotate else 'N'}/mm^3")
    if r.kind == "c":
        osc = 2.0 * r.rate if r.rate_osc is None else r.rate_osc  # the default eps_O is 2 eps
        parts.append(f"oscillation rate {num(osc / oscale)} {per}")
        parts.append(f"window {r.window}")
    parts.append(f"sign {'+' if r.sign > 0 else '-'}")
    if r.bound is not None:
        parts.append(f"bound {num(r.bound / oscale)} {unit}")
    if r.leak is not None:
        parts.append(f"leak {num(r.leak)}" + ("" if r.leak_per is None else
                     f" per {num(r.leak_per)} {'N*m' if rotate else 'N'}"))
    if r.deadzone is not None:
        parts.append(f"deadzone {num(r.deadzone)} {'N*m' if rotate else 'N'}")
    return ", ".join(parts)


def show_controller(spec: ControllerSpec) -> list[str]:
    out_var = spec.output
    oscale = scale_of(out_var.unit)
    parts = spec.controller.partitions
    axis = f" {out_var.axis}" if out_var.motion == "translate" else " about z"
    lines = [f"controller {spec.name}: {out_var.name} = {out_var.motion} {out_var.arm}{axis} "
             f"({out_var.unit} per cycle), {spec.controller.vertices.size} vertices, "
             f"{len(spec.written)} of them set by the rules written"]
    if spec.learning:
        lines.append("  learning: " + describe_learning(spec.learning, out_var.unit,
                                                       out_var.motion == "rotate"))
    for var, part in zip(spec.inputs, parts, strict=True):
        iscale = scale_of(var.unit)
        lines.append(f"  input {var.name}: {var.signal.label()} in [{num(part.lo / iscale)}, "
                     f"{num(part.hi / iscale)}] {var.unit}, order {part.order}, "
                     f"{part.n_core} terms + {2 * part.n_virtual} virtual")
        # each term's support (the outer ones reach past the universe: docs/fuzzy.md), in
        # one aligned column
        names = term_names(var, part)
        spans = [f"({num(a / iscale)}, {num(b / iscale)}) {var.unit}"
                 for a, b in (part.support(i) for i in range(len(names)))]
        width = max(len(sp) for sp in spans)
        for i, (name, span) in enumerate(zip(names, spans, strict=True)):
            kind = "core" if i in part.core_range else "virtual"
            lines.append(f"    {i:>3} {name:<14} {span:<{width}}  {kind}")
    singles = ", ".join(f"{k} = {num(v / oscale) if v is not None else '?'}"
                        for k, v in out_var.singletons.items())
    lines.append(f"  output {out_var.name} singletons ({out_var.unit}): {singles}")
    lines.append(f"  rule table = initial vertices in {out_var.unit} (rule: written; core: not "
                 "written, starts at 0; marginal: generated, copies the core rule shown):")
    written = spec.written
    names = [term_names(var, part) for var, part in zip(spec.inputs, parts, strict=True)]
    header = "    " + "  ".join(f"{v.name:<10}" for v in spec.inputs) + f"  {out_var.name}"
    lines.append(header)
    mask = spec.controller.core_mask()
    vertices = spec.controller.vertices
    for index in itertools.product(*(range(p.n_basis) for p in parts)):
        value = float(vertices[index])
        # a written vertex (core or marginal) is its own source; a generated one copies one
        source = index if index in written else marginal_source(parts, index)
        if index in written:
            mark = "rule"
        elif mask[index]:
            mark = "core"
        else:
            mark = "marginal <- " + ", ".join(names[j][i] for j, i in enumerate(source))
        terms = "  ".join(f"{names[j][i]:<10}" for j, i in enumerate(index))
        single = singleton_of(spec, source, value)
        shown = f"{num(value / oscale)} {out_var.unit}" + (f" ({single})" if single else "")
        lines.append(f"    {terms}  {shown:<28} {mark}")
    return lines


def _common(a: tuple[Via, ...], b: tuple[Via, ...]) -> int:
    """How many leading `do`s two phases share (a `do` is known by where it is written)."""
    n = 0
    while n < min(len(a), len(b)) and a[n] == b[n]:
        n += 1
    return n


def phase_list(phases: Sequence[Phase]) -> str:
    """`do find_hole [move, approach], hold`: the phases in order, each run of phases one `do`
    inlined grouped under it, nested as the sequences nest."""
    groups: list[list[str]] = [[]]  # the open groups, outermost first
    at: tuple[Via, ...] = ()  # the `do`s of the open groups
    for phase in [*phases, None]:  # None closes every group still open
        via = phase.via if phase is not None else ()
        while len(at) > _common(at, via):
            inner = groups.pop()
            groups[-1].append(f"do {at[-1].sequence} [{', '.join(inner)}]")
            at = at[:-1]
        for do in via[len(at):]:
            groups.append([])
            at = (*at, do)
        if phase is not None:
            groups[-1].append(phase.name)
    return ", ".join(groups[0])


def show_program(program: Program, only: tuple[str, ...] = ()) -> str:
    """The whole program, or only the controllers named in `only` (unknown names: KeyError)."""
    for name in only:
        if name not in program.controllers:
            known = ", ".join(program.controllers)
            raise KeyError(f"no controller {name!r} in {program.source_path} (it has {known})")
    lines = [f"skill {program.name} ({program.source_path}), main task {program.main_task}"]
    for spec in program.controllers.values():
        if only and spec.name not in only:
            continue
        lines.append("")
        lines.extend(show_controller(spec))
    lines.append("")
    for task in program.tasks.values():
        phases = phase_list(task.phases)
        term = f"; terminate on {', '.join(g.label for g in task.terminate)}" if task.terminate \
            else ""
        lines.append(f"task {task.name}: {phases}{term}")
    for stage in program.curriculum:
        learn = ", ".join(stage.learn) or "nothing"
        times = f"up to x{stage.repeat} until settled" if stage.settle else f"x{stage.repeat}"
        lines.append(f"stage {stage.name}: task {stage.task} {times}, learns {learn}")
    return "\n".join(lines) + "\n"
