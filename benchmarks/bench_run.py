"""Benchmark: wall time of `skilllang run skills/screw.skill` against bare PyBullet stepping.

All figures come from this one run, on this machine: the full run (interpreter, controllers,
learning and the Rerun recording, on the real PyBulletCell) against a bare `stepSimulation`
loop of the same scene for the same number of physics steps, plus the cell alone (`Cell.step`
with no commands) and the run without recording, to show where the time goes. The machine is
shared and its speed drifts over a minute: each of `--rounds` rounds times a recorded run, a
bare loop, a run without recording and a bare loop again, back to back; a round's ratios are
against its own bare loops, and the headline ratios are the medians of the rounds'.
Targets (issue 4): overhead_vs_bare <= 1.5 and realtime_factor >= 5; overhead_vs_cell isolates
what the interpreter and the recording add to the cell's own stepping.
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pybullet as pb

from skilllang.cell import PyBulletCell, Scenario, load_scenario
from skilllang.compile import Program, compile_file
from skilllang.record import Recorder
from skilllang.runtime import RunOptions, RunResult, fuzzy_laws, run_program

ROOT = Path(__file__).resolve().parent.parent


def timed(spent: dict[str, float], key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """`fn` wrapped so that its wall time adds to spent[key] (a perf_counter pair per call)."""
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[key] += time.perf_counter() - t
    return wrapper


def timed_run(program: Program, scenario: Scenario, seed: int, record: Path | None,
              spent: dict[str, float] | None = None) -> tuple[float, RunResult]:
    """Wall time of run_program (the interpreter loop, resets included) and its result. With
    `spent`, the time inside Cell.step and in the recording (poses and logging) is added up."""
    cell = PyBulletCell()
    recorder = Recorder(record, {"bench": True}, arms=tuple(cell.arms)) if record else None
    if spent is not None:
        cell.step = timed(spent, "cell_step", cell.step)  # type: ignore[method-assign]
        cell.body_poses = timed(spent, "record", cell.body_poses)  # type: ignore[method-assign]
        if recorder is not None:
            for name in ("log_cycle", "log_event", "end_practice", "close"):
                setattr(recorder, name, timed(spent, "record", getattr(recorder, name)))
    try:
        t0 = time.perf_counter()
        result = run_program(program, cell, scenario, RunOptions(seed=seed), fuzzy_laws(program),
                             recorder)
        if recorder is not None:
            recorder.close()  # flushing the columns is part of the recording's cost
        wall = time.perf_counter() - t0
    finally:
        if recorder is not None:
            recorder.close()
        cell.close()
    return wall, result


def bare_loop(scenario: Scenario, seed: int, physics_steps: int) -> float:
    """Wall time of `physics_steps` bare stepSimulation calls on the same, freshly reset scene."""
    cell = PyBulletCell()
    try:
        cell.reset(scenario, seed)
        client = cell.client
        t0 = time.perf_counter()
        for _ in range(physics_steps):
            pb.stepSimulation(physicsClientId=client)
        return time.perf_counter() - t0
    finally:
        cell.close()


def cell_loop(scenario: Scenario, seed: int, cycles: int) -> float:
    """Wall time of the cell alone: `cycles` Cell.step calls with no commands."""
    cell = PyBulletCell()
    try:
        cell.reset(scenario, seed)
        t0 = time.perf_counter()
        for _ in range(cycles):
            cell.step()
        return time.perf_counter() - t0
    finally:
        cell.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skill", type=Path, default=ROOT / "skills" / "screw.skill")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3,
                    help="interleaved rounds of recorded run, bare loop, run, bare loop")
    args = ap.parse_args(argv)

    program = compile_file(args.skill)
    scenario = load_scenario(program.scenario or "default")
    recs, norecs, bares, rec_ratios, norec_ratios = [], [], [], [], []
    for _ in range(max(args.rounds, 1)):
        with tempfile.TemporaryDirectory() as tmp:
            rrd = Path(tmp) / "bench.rrd"
            wall_rec, result = timed_run(program, scenario, args.seed, rrd)
            rrd_bytes = rrd.stat().st_size
        steps = result.physics_steps
        bare_rec = bare_loop(scenario, args.seed, steps)
        wall_norec, _ = timed_run(program, scenario, args.seed, None)
        bare_norec = bare_loop(scenario, args.seed, steps)
        recs.append(wall_rec)
        norecs.append(wall_norec)
        bares += [bare_rec, bare_norec]
        rec_ratios.append(wall_rec / bare_rec)
        norec_ratios.append(wall_norec / bare_norec)
    cycles = sum(p.cycles for p in result.practice)
    sim_time = sum(p.sim_time_s for p in result.practice)
    wall_rec, wall_norec = statistics.median(recs), statistics.median(norecs)
    # an instrumented run: where the wall time of a recorded run goes
    spent = {"cell_step": 0.0, "record": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        wall_inst, _ = timed_run(program, scenario, args.seed, Path(tmp) / "inst.rrd", spent)
    bares.append(bare_loop(scenario, args.seed, steps))
    shares = {
        "cell_step": spent["cell_step"] / wall_inst,
        "recording": spent["record"] / wall_inst,
        "interpreter": 1.0 - (spent["cell_step"] + spent["record"]) / wall_inst,
    }
    wall_bare = statistics.median(bares)
    wall_cell = cell_loop(scenario, args.seed, cycles)

    figures = {
        "skill": str(args.skill.relative_to(ROOT) if args.skill.is_relative_to(ROOT)
                     else args.skill),
        "success": result.success,
        "practice_steps": len(result.practice),
        "physics_steps": steps,
        "control_cycles": cycles,
        "sim_time_s": round(sim_time, 3),
        "wall_run_recording_s": round(wall_rec, 3),
        "wall_run_no_recording_s": round(wall_norec, 3),
        "wall_cell_only_s": round(wall_cell, 3),
        "wall_bare_loop_s": round(wall_bare, 3),
        "wall_bare_loops_s": [round(b, 3) for b in bares],
        "wall_runs_recording_s": [round(w, 3) for w in recs],
        "recording_bytes": rrd_bytes,
        "overhead_vs_bare": round(statistics.median(rec_ratios), 3),
        "overhead_rounds": [round(r, 3) for r in rec_ratios],
        "overhead_no_recording_vs_bare": round(statistics.median(norec_ratios), 3),
        "cell_only_vs_bare": round(wall_cell / wall_bare, 3),
        # what this layer adds on top of the cell: interpreter, controllers, learning, recording
        "overhead_vs_cell": round(wall_rec / wall_cell, 3),
        "realtime_factor": round(sim_time / wall_rec, 2),
        # an instrumented recorded run: shares of its wall time, and the cell's stepping in it
        # (the moving, in-contact scene) against the bare loop of the idle scene
        "share_of_run": {k: round(v, 3) for k, v in shares.items()},
        "run_cell_step_vs_bare": round(spent["cell_step"] / wall_bare, 3),
        "targets": {"overhead_vs_bare": "<= 1.5", "realtime_factor": ">= 5"},
    }
    print(f"screw run: {len(result.practice)} practice steps, {cycles} cycles, {steps} physics "
          f"steps, {sim_time:.2f} s simulated, success {result.success}")
    print(f"  bare stepSimulation loop      {wall_bare:7.3f} s   1.00x   (median of "
          f"{', '.join(f'{b:.2f}' for b in bares)} s)")
    print(f"  cell only (Cell.step)         {wall_cell:7.3f} s   {wall_cell / wall_bare:.2f}x")
    print(f"  run without recording         {wall_norec:7.3f} s   "
          f"{statistics.median(norec_ratios):.2f}x   (median of the rounds' ratios)")
    print(f"  run with recording            {wall_rec:7.3f} s   "
          f"{statistics.median(rec_ratios):.2f}x   (rounds "
          f"{', '.join(f'{r:.2f}' for r in rec_ratios)}x)")
    print(f"  run with recording / cell only {wall_rec / wall_cell:6.2f}x")
    print(f"  real-time factor (recording)  {sim_time / wall_rec:7.2f}x")
    print(f"  instrumented recorded run: Cell.step {100 * shares['cell_step']:.0f}%, recording "
          f"{100 * shares['recording']:.0f}%, interpreter and controllers "
          f"{100 * shares['interpreter']:.0f}%; Cell.step in the run / bare loop "
          f"{spent['cell_step'] / wall_bare:.2f}x")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
