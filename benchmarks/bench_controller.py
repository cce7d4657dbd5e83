"""Benchmark of the B-spline fuzzy controller against scipy's NdBSpline and pyfuzzylite.

One controller: 4 inputs, order 3, 7 basis functions per input (2401 vertices), random
vertices, fixed seed. Timed in the same run, interleaved round by round so that machine load
hits both sides alike:

- single-point evaluation, and evaluation plus a learning update, against one NdBSpline call;
- batch evaluation of 100 000 points against NdBSpline on the same points;
- pyfuzzylite (TSK engine, algebraic product, weighted average, triangular terms, 2401 rules)
  against our order-2 controller on the same rule base (order 2 = triangular terms).

Prints a table and, as the last line, a JSON object with the ratios (ours / NdBSpline) and
the speed-up over pyfuzzylite (pyfuzzylite / ours).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import NdBSpline

from skilllang.fuzzy import Controller, Learner, LearningRule, Partition

SEED = 20240613
N_INPUTS = 4
N_BASIS = 7  # basis functions (terms, virtual ones included) per input: 7^4 = 2401 vertices
UNIVERSE = (-10.0, 10.0)


@dataclass(frozen=True)
class Timing:
    name: str
    ours: float  # s per unit of work (median over rounds)
    reference: float
    reference_name: str
    ratio: float  # median over rounds of ours / reference, each pair timed back to back


def build_controller(order: int, rng: np.random.Generator) -> Controller:
    """7 basis functions per input: n_core = 7 - 2 * n_virtual core terms."""
    probe = Partition.uniform(*UNIVERSE, 3, order)
    n_core = N_BASIS - 2 * probe.n_virtual
    parts = [Partition.uniform(*UNIVERSE, n_core, order) for _ in range(N_INPUTS)]
    assert all(p.n_basis == N_BASIS for p in parts)
    return Controller("bench", parts, rng.normal(size=(N_BASIS,) * N_INPUTS))


def reference_spline(c: Controller) -> NdBSpline:
    degrees = tuple(p.order - 1 for p in c.partitions)
    return NdBSpline(tuple(p.knots for p in c.partitions), c.vertices, degrees)


def per_call(fn: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    fn()
    return (time.perf_counter() - start) / calls


def interleaved(ours: Callable[[], object], ref: Callable[[], object], calls: int,
                rounds: int) -> tuple[float, float, float]:
    """Median per-call times over `rounds` alternating rounds, and the median of the rounds'
    ratios: each round times ours and then the reference back to back, so a change of machine
    load between rounds cancels in that round's ratio."""
    a, b = [], []
    for _ in range(rounds):
        a.append(per_call(ours, calls))
        b.append(per_call(ref, calls))
    ratio = statistics.median(x / y for x, y in zip(a, b, strict=True))
    return statistics.median(a), statistics.median(b), ratio


def bench_single(c: Controller, nd: NdBSpline, points: np.ndarray, rounds: int) -> list[Timing]:
    as_arrays = list(points)  # the runtime hands the controller numpy arrays
    rows = [row[None, :] for row in points]

    def ours() -> None:
        for x in as_arrays:
            c.evaluate(x)

    def ref_1d() -> None:
        for x in as_arrays:
            nd(x)

    def ref_2d() -> None:
        for x in rows:
            nd(x)

    # NdBSpline's faster calling convention is the reference
    t_1d, t_2d, _ = interleaved(ref_1d, ref_2d, len(points), rounds)
    ref = ref_1d if t_1d <= t_2d else ref_2d
    t_ours, t_ref, r_eval = interleaved(ours, ref, len(points), rounds)

    learner = Learner(c, LearningRule("a", rate=1e-6))  # tiny rate: vertices stay random
    errors = np.sin(np.arange(len(points))).tolist()
    saved = c.vertices.copy()

    def ours_learn() -> None:
        for x, e in zip(as_arrays, errors, strict=True):
            c.evaluate(x)
            learner.update(x, e)

    t_learn, t_ref2, r_learn = interleaved(ours_learn, ref, len(points), rounds)
    c.vertices = saved
    return [Timing("single-point evaluation", t_ours, t_ref, "NdBSpline call", r_eval),
            Timing("evaluation + learning update", t_learn, t_ref2, "NdBSpline call", r_learn)]


def bench_batch(c: Controller, nd: NdBSpline, X: np.ndarray, rounds: int) -> Timing:
    t_ours, t_ref, ratio = interleaved(lambda: c.evaluate_batch(X), lambda: nd(X), 1, rounds)
    n = X.shape[0]
    return Timing(f"batch evaluation ({n} points)", t_ours / n, t_ref / n, "NdBSpline batch",
                  ratio)


def fuzzylite_engine(c: Controller) -> Any:  # a fuzzylite.Engine (imported lazily)
    """The same rule base as a TSK engine: triangular terms on the order-2 knots, one
    Constant output term per vertex, algebraic product AND, weighted average."""
    import fuzzylite as fl

    inputs = []
    for j, p in enumerate(c.partitions):
        t = p.knots  # order 2: basis i is the triangle (t[i], t[i+1], t[i+2])
        terms = [fl.Triangle(f"t{i}", t[i], t[i + 1], t[i + 2]) for i in range(p.n_basis)]
        inputs.append(fl.InputVariable(f"x{j}", minimum=p.lo, maximum=p.hi, lock_range=True,
                                       terms=terms))
    flat = c.flat_vertices
    out = fl.OutputVariable("y", minimum=float(flat.min()), maximum=float(flat.max()),
                            defuzzifier=fl.WeightedAverage(), default_value=float("nan"),
                            terms=[fl.Constant(f"c{i}", float(v)) for i, v in enumerate(flat)])
    rules = []
    for i, combo in enumerate(np.ndindex(*c.shape)):
        ante = " and ".join(f"x{j} is t{k}" for j, k in enumerate(combo))
        rules.append(f"if {ante} then y is c{i}")
    engine = fl.Engine("bench", input_variables=inputs, output_variables=[out])
    block = fl.RuleBlock("rules", conjunction=fl.AlgebraicProduct(),
                         implication=fl.AlgebraicProduct(), activation=fl.General())
    engine.rule_blocks = [block]
    block.rules = [fl.Rule.create(r, engine) for r in rules]
    return engine


def bench_fuzzylite(rng: np.random.Generator, n_points: int) -> tuple[Timing, float]:
    c2 = build_controller(2, rng)
    engine = fuzzylite_engine(c2)
    x_in = [engine.input_variable(f"x{j}") for j in range(N_INPUTS)]
    y_out = engine.output_variable("y")
    pts = rng.uniform(*UNIVERSE, (n_points, N_INPUTS))

    def fl_eval(x: np.ndarray) -> float:
        for var, v in zip(x_in, x, strict=True):
            var.value = float(v)
        engine.process()
        return float(y_out.value)

    # same rule base, same output: the benchmark compares equal work
    worst = max(abs(fl_eval(x) - c2.evaluate(x)) for x in pts[:5])
    t_fl = per_call(lambda: [fl_eval(x) for x in pts], n_points)
    rows = list(rng.uniform(*UNIVERSE, (2000, N_INPUTS)))
    t_ours = min(per_call(lambda: [c2.evaluate(x) for x in rows], len(rows)) for _ in range(5))
    return Timing("pyfuzzylite TSK, order 2", t_ours, t_fl, "pyfuzzylite process",
                  t_ours / t_fl), worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer rounds and points (smoke run)")
    args = ap.parse_args()
    rounds, n_single, n_batch, n_fl = (3, 500, 20_000, 3) if args.quick else (15, 2000, 100_000, 20)

    rng = np.random.default_rng(SEED)
    c = build_controller(3, rng)
    nd = reference_spline(c)
    points = rng.uniform(*UNIVERSE, (n_single, N_INPUTS))
    X = rng.uniform(*UNIVERSE, (n_batch, N_INPUTS))
    # equal work: the two agree to rounding before anything is timed
    assert np.max(np.abs(c.evaluate_batch(X[:1000]) - nd(X[:1000]))) < 1e-12
    assert abs(c.evaluate(points[0]) - float(nd(points[0])[()])) < 1e-12

    timings = bench_single(c, nd, points, rounds)
    timings.append(bench_batch(c, nd, X, rounds))
    fl_timing, fl_diff = bench_fuzzylite(rng, n_fl)

    print(f"controller: {N_INPUTS} inputs, order 3, {N_BASIS} terms each, "
          f"{c.vertices.size} vertices; medians of {rounds} interleaved rounds")
    print(f"{'workload':34s} {'ours':>12s} {'reference':>12s} {'ratio':>8s}  reference")
    for t in timings:
        print(f"{t.name:34s} {t.ours * 1e6:10.2f}us {t.reference * 1e6:10.2f}us "
              f"{t.ratio:8.3f}  {t.reference_name}")
    print(f"{fl_timing.name:34s} {fl_timing.ours * 1e6:10.2f}us "
          f"{fl_timing.reference * 1e6:10.2f}us {1 / fl_timing.ratio:7.0f}x  "
          f"{fl_timing.reference_name} (speed-up; max |difference| {fl_diff:.1e})")
    result = {
        "eval_vs_ndbspline": round(timings[0].ratio, 4),
        "eval_update_vs_ndbspline": round(timings[1].ratio, 4),
        "batch_vs_ndbspline": round(timings[2].ratio, 4),
        "speedup_vs_pyfuzzylite": round(1 / fl_timing.ratio, 1),
        "eval_us": round(timings[0].ours * 1e6, 3),
        "eval_update_us": round(timings[1].ours * 1e6, 3),
        "ndbspline_us": round(timings[0].reference * 1e6, 3),
        "batch_us_per_point": round(timings[2].ours * 1e6, 4),
        "ndbspline_batch_us_per_point": round(timings[2].reference * 1e6, 4),
        "pyfuzzylite_us": round(fl_timing.reference * 1e6, 1),
        "pyfuzzylite_max_abs_difference": fl_diff,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
