"""The one Lark Transformer that turns a parse tree into the typed AST, keeping source spans."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lark import Token, Transformer, v_args

from skilllang.syntax import ast

_KEYWORD_TOKENS = ast.RULE_KEYWORDS  # named keyword terminals kept in the tree


def span_of(meta: Any) -> ast.Span:
    if getattr(meta, "empty", True):
        return ast.Span(1, 1, 1, 1)
    return ast.Span(meta.line, meta.column, meta.end_line, meta.end_column)


def token_span(tok: Token) -> ast.Span:
    return ast.Span(tok.line or 1, tok.column or 1, tok.end_line or 1, tok.end_column or 1)


def ident(tok: Token) -> ast.Ident:
    return ast.Ident(str(tok), token_span(tok))


def _names(children: tuple[Any, ...]) -> tuple[ast.Ident, ...]:
    return tuple(
        ident(c) for c in children if isinstance(c, Token) and c.type not in _KEYWORD_TOKENS
    )


@dataclass(frozen=True)
class _Repeat:
    """A stage's `repeat N [until settled]`, until the stage callback takes it apart."""

    count: ast.Count | None
    settle: ast.Span | None


@v_args(meta=True, inline=True)
class ToAst(Transformer):
    """Tree -> ast.*; every callback is small and total (no checks: the compiler does those)."""

    def start(self, meta, *items):
        return tuple(items)

    # ---- tokens --------------------------------------------------------------------------
    def quantity(self, meta, number, unit=None):
        return ast.Quantity(float(number), str(number), str(unit) if unit else None, span_of(meta),
                            token_span(unit) if unit else None)

    def count(self, meta, number):
        return ast.Count(float(number), str(number), span_of(meta))

    def signal_name(self, meta, tok):
        return tok

    def signal(self, meta, name, *args):
        return ast.Signal(ident(name), _names(args), span_of(meta))

    # ---- header --------------------------------------------------------------------------
    def skill_decl(self, meta, name):
        return ast.NameDecl("skill", ident(name), span_of(meta))

    def scenario_decl(self, meta, name):
        return ast.NameDecl("scenario", ident(name), span_of(meta))

    def main_decl(self, meta, name):
        return ast.NameDecl("main", ident(name), span_of(meta))

    # ---- inputs --------------------------------------------------------------------------
    def universe(self, meta, lo, hi):
        return (lo, hi)

    def order_opt(self, meta, count):
        return ast.Order(count, span_of(meta))

    def granularity_opt(self, meta, count):
        return ast.Granularity(count, span_of(meta))

    def knots_opt(self, meta, *values):
        return ast.Knots(tuple(values), span_of(meta))

    def terms_opt(self, meta, *names):
        return ast.Terms(_names(names), span_of(meta))

    def input_decl(self, meta, name, signal, universe, *options):
        lo, hi = universe
        return ast.InputDecl(ident(name), signal, lo, hi, tuple(options), span_of(meta))

    # ---- outputs -------------------------------------------------------------------------
    def motion_kind(self, meta, tok):
        return tok

    def motion(self, meta, kind, *args):
        return ast.Motion(ident(kind), _names(args), span_of(meta))

    def singleton(self, meta, name, value):
        quantity = value if isinstance(value, ast.Quantity) else None
        return ast.Singleton(ident(name), quantity, span_of(meta))

    def singletons(self, meta, *items):
        return tuple(items)

    def output_decl(self, meta, name, motion, unit, singletons=()):
        return ast.OutputDecl(ident(name), motion, ident(unit), tuple(singletons), span_of(meta))

    # ---- controllers ---------------------------------------------------------------------
    def condition(self, meta, name, _is, term):
        return ast.Condition(ident(name), ident(term), span_of(meta))

    def rule(self, meta, *children):
        conditions = tuple(c for c in children if isinstance(c, ast.Condition))
        output, singleton = _names(children)[-2:]
        return ast.Rule(conditions, output, singleton, span_of(meta))

    def _learn(self, key, meta, value):
        return ast.LearnOption(key, value, span_of(meta))

    def rate_opt(self, meta, q):
        return self._learn("rate", meta, q)

    def halve_opt(self, meta, c):
        return self._learn("halve_every", meta, c)

    def min_opt(self, meta, q):
        return self._learn("min", meta, q)

    def gamma_opt(self, meta, q):
        return self._learn("gamma", meta, q)

    def oscillation_opt(self, meta, q):
        return self._learn("oscillation", meta, q)

    def window_opt(self, meta, c):
        return self._learn("window", meta, c)

    def sign_opt(self, meta, tok):
        return self._learn("sign", meta, str(tok))

    def bound_opt(self, meta, q):
        return self._learn("bound", meta, q)

    def leak_opt(self, meta, q, per=None):
        leak = self._learn("leak", meta, q)
        # `leak S per E`: two options, the second at its quantity (learn_clause flattens them)
        return leak if per is None else (leak, ast.LearnOption("leak_per", per, per.span))

    def deadzone_opt(self, meta, q):
        return self._learn("deadzone", meta, q)

    def learn_clause(self, meta, kind, *options):
        flat = tuple(o for opt in options for o in (opt if isinstance(opt, tuple) else (opt,)))
        return ast.LearnClause(ident(kind), flat, span_of(meta))

    def controller_decl(self, meta, name, output, *rest):
        inputs = _names(tuple(r for r in rest if isinstance(r, Token)))
        rules = tuple(r for r in rest if isinstance(r, ast.Rule))
        learn = next((r for r in rest if isinstance(r, ast.LearnClause)), None)
        return ast.ControllerDecl(ident(name), ident(output), inputs, rules, learn, span_of(meta))

    # ---- guards --------------------------------------------------------------------------
    def threshold(self, meta, signal, op, value, held=None):
        return ast.Threshold(signal, str(op), value, False, span_of(meta), held)

    def abs_threshold(self, meta, signal, op, value, held=None):
        return ast.Threshold(signal, str(op), value, True, span_of(meta), held)

    def held(self, meta, duration):
        return duration

    def impulse(self, meta, signal, op, value, window):
        return ast.Impulse(signal, str(op), value, window, False, span_of(meta))

    def abs_impulse(self, meta, signal, op, value, window):
        return ast.Impulse(signal, str(op), value, window, True, span_of(meta))

    def mean(self, meta, signal, op, value, window):
        return ast.Mean(signal, str(op), value, window, False, span_of(meta))

    def abs_mean(self, meta, signal, op, value, window):
        return ast.Mean(signal, str(op), value, window, True, span_of(meta))

    def timeout(self, meta, duration):
        return ast.Timeout(duration, span_of(meta))

    def all_of(self, meta, *children):
        return ast.AllOf(tuple(c for c in children if not isinstance(c, Token)), span_of(meta))

    def label(self, meta, name):
        return ident(name)

    def until_guard(self, meta, cond, label=None):
        return ast.Guard("done", cond, label, span_of(meta))

    def fail_guard(self, meta, *children):
        rest = [c for c in children if not (isinstance(c, Token) and c.type == "IF")]
        cond, label = rest[0], (rest[1] if len(rest) > 1 else None)
        return ast.Guard("fail", cond, label, span_of(meta))

    # ---- phases --------------------------------------------------------------------------
    def phase_kind(self, meta, tok):
        return tok

    def _setting(self, key, meta, q):
        return ast.Setting(key, q, span_of(meta))

    def speed_opt(self, meta, q):
        return self._setting("speed", meta, q)

    def radius_opt(self, meta, q):
        return self._setting("radius", meta, q)

    def pitch_opt(self, meta, q):
        return self._setting("pitch", meta, q)

    def for_opt(self, meta, q):
        return self._setting("for", meta, q)

    def force_opt(self, meta, axis, q):
        return ast.Desired("force", ident(axis), q, span_of(meta))

    def torque_opt(self, meta, axis, q):
        return ast.Desired("torque", ident(axis), q, span_of(meta))

    def using_opt(self, meta, *names):
        return ast.Using(_names(names), span_of(meta))

    def offset(self, meta, *children):
        axis = ident(children[0]) if len(children) == 2 else None
        return ast.Offset(axis, children[-1], span_of(meta))

    def by_opt(self, meta, *offsets):
        return ast.By(tuple(offsets), span_of(meta))

    def regrasp_opt(self, meta, margin, back=None):
        return ast.Regrasp(margin, back, span_of(meta))

    def frame_opt(self, meta, name):
        return ast.Frame(ident(name), span_of(meta))

    def phase(self, meta, kind, *rest):
        arm = ident(rest[0]) if rest and isinstance(rest[0], Token) else None
        options = tuple(r for r in rest if not isinstance(r, Token | ast.Guard))
        guards = tuple(r for r in rest if isinstance(r, ast.Guard))
        return ast.PhaseDecl(ident(kind), arm, options, guards, span_of(meta))

    def terminate(self, meta, cond, label=None):
        return ast.Terminate(cond, label, span_of(meta))

    def do_step(self, meta, name):
        return ast.DoStep(ident(name), span_of(meta))

    def task_decl(self, meta, name, *steps):
        return ast.TaskDecl(ident(name), tuple(steps), span_of(meta))

    def sequence_decl(self, meta, name, *steps):
        return ast.SequenceDecl(ident(name), tuple(steps), span_of(meta))

    # ---- curriculum ----------------------------------------------------------------------
    def stage_learn(self, meta, *names):
        return _names(names)

    def settle(self, meta):
        return span_of(meta)

    def stage_repeat(self, meta, count, settle=None):
        return _Repeat(count, settle)

    def stage(self, meta, name, task, *rest):
        learn = next((r for r in rest if isinstance(r, tuple)), ())
        rep = next((r for r in rest if isinstance(r, _Repeat)), _Repeat(None, None))
        return ast.StageDecl(ident(name), ident(task), learn, rep.count, span_of(meta),
                             rep.settle)

    def curriculum_decl(self, meta, *stages):
        return ast.CurriculumDecl(tuple(stages), span_of(meta))
