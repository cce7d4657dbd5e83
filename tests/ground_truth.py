"""Ground truth of the shipped skills' tasks from the cell's part poses: was the task physically
done at the end of each practice step? For tests, and as a script that runs skills over
scenario settings and lists where the reported success and the truth disagree.

    PYTHONPATH=. python tests/ground_truth.py slot --seed 0 --set block_position_error_mm=50

The run is the one `skilllang run` makes (same plan, options and laws, no recording); a probe
on the progress callback (every cycle) samples what the step's final diagnostics cannot show:
the ledge's start pose and, in grind, the ledge's contact with the bar while it moves.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb

ROOT = Path(__file__).resolve().parent.parent
THREAD = {"free": 0.0, "on_start": 1.0, "engaged": 2.0, "jammed": 3.0, "seated": 4.0}
TOL = 1e-4  # m: numerical slack on a geometric bound


@dataclass
class StepTrace:
    """What the probe saw in one practice step."""

    start: dict[str, float] = field(default_factory=dict)  # diagnostics after the first cycle
    phases: list[str] = field(default_factory=list)  # phase name per cycle
    contact_n: list[float] = field(default_factory=list)  # grind: ledge-bar normal force, N
    ledge_y: list[float] = field(default_factory=list)


class Probe:
    """A progress callback (progress_every = 1) that samples the cell's parts every cycle;
    `watch(cell, progress)`, if given, is called after it (a test's own sampling)."""

    def __init__(self, cell: Any, watch: Callable[[Any, Any], None] | None = None) -> None:
        self.cell = cell
        self.watch = watch
        self.steps: dict[int, StepTrace] = {}

    def __call__(self, p: Any) -> None:
        self._sample(p)
        if self.watch is not None:
            self.watch(self.cell, p)

    def _sample(self, p: Any) -> None:
        trace = self.steps.setdefault(p.practice, StepTrace())
        scene = self.cell._scene
        if not trace.start:
            trace.start = dict(self.cell.diagnostics())
            parts = scene.parts
            for name in ("peg", "bar"):
                if name in parts:
                    pos, _ = pb.getBasePositionAndOrientation(parts[name],
                                                              physicsClientId=self.cell.client)
                    for i, k in enumerate("xyz"):
                        trace.start[f"{name}.{k}"] = float(pos[i])
        trace.phases.append(p.phase)
        if scene.task == "grind":
            c = self.cell.client
            points = pb.getContactPoints(scene.parts["ledge"], scene.parts["bar"],
                                         physicsClientId=c)
            trace.contact_n.append(float(sum(pt[9] for pt in points)))
            pos, _ = pb.getBasePositionAndOrientation(scene.parts["ledge"], physicsClientId=c)
            trace.ledge_y.append(float(pos[1]))


@dataclass(frozen=True)
class Truth:
    done: bool
    why: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "done", bool(self.done))  # a numpy bool does not serialise


# into_thread's bar: the bolt's turns since the thread engaged. The skill turns the hand 360 deg
# (the bolt 1.00 turn on the default seeds); a bolt the hand lost half a turn in (grip 4 N:
# 0.5-0.6 turns) must not pass.
INTO_THREAD_TURNS = 0.8


def _screw_truth(task: str, d: dict[str, float]) -> Truth:
    state = d.get("thread_state", -1.0)
    names = {v: k for k, v in THREAD.items()}
    in_thread = state in (THREAD["engaged"], THREAD["jammed"], THREAD["seated"])
    # engaged_turns counts from the angle at which the helix stands at the thread top, one
    # turn before the one at which the bolt engages (docs/thread.md): it reads 1 on engaging,
    # and a bolt turned back under 1 is on the start flank again
    advanced = d.get("thread.engaged_turns", 0.0) - 1.0 if in_thread else 0.0
    held = d.get("bolt_hand.holding", 0.0) == 1.0
    what = (f"thread {names.get(state, state)}, "
            + (f"{advanced:.2f} turns in since it engaged, " if in_thread else "")
            + f"{d.get('thread.turns', 0.0):.2f} turns since the reset, "
            f"depth {1e3 * d.get('thread.depth', 0.0):.1f} mm, "
            f"bolt {'held' if held else 'not held'} by the bolt-hand")
    if task in ("screw", "screw_both"):
        return Truth(state == THREAD["seated"], what)
    if task == "into_thread":  # the bolt a turn into the thread, the hand still holding it
        return Truth(state == THREAD["engaged"] and advanced > INTO_THREAD_TURNS and held, what)
    # thread_hold, small_turns: the bolt found the hole, its tip sits in the hole's mouth
    # (on_start is exactly that: below the face, within the chamfer; or further in, engaged),
    # and the hand still holds it for the next stage
    return Truth(state in (THREAD["on_start"], THREAD["engaged"]) and held, what)


def _transport_truth(trace: StepTrace, d: dict[str, float]) -> Truth:
    s = trace.start
    moved = np.array([d[f"ledge.{k}"] - s[f"ledge.{k}"] for k in "xyz"]) * 1e3
    held = d["bolt_hand.holding"] == 1.0 and d["nut_hand.holding"] == 1.0
    ok = held and float(np.abs(moved - [60.0, 20.0, 0.0]).max()) < 3.0
    return Truth(ok, f"ledge moved {np.round(moved, 1).tolist()} mm (60, 20, 0), "
                     f"{'held' if held else 'dropped'}")


def _grind_truth(trace: StepTrace) -> Truth:
    force = np.array(trace.contact_n)
    in_move = np.array([ph == "move" for ph in trace.phases])
    if not in_move.any():
        return Truth(False, "never reached the grinding move")
    f = force[in_move][25:]  # the contact settles in the first 0.5 s
    y = np.array(trace.ledge_y)[in_move]
    ground = abs(y[-1] - y[0]) * 1e3
    if f.size == 0:  # the move ended within its first 0.5 s
        return Truth(False, f"the move ended after {in_move.sum()} cycles, {ground:.0f} of "
                            f"120 mm")
    touching = f > 0.5
    ok = touching.mean() >= 0.95 and ground > 115.0
    return Truth(ok, f"ledge on the bar in {100 * touching.mean():.0f}% of the move's cycles, "
                     f"{ground:.0f} of 120 mm, true force mean {f.mean():.2f} N")


def _hole_truth(trace: StepTrace, d: dict[str, float]) -> Truth:
    s = trace.start
    clearance = d["scene.hole_half_side"] - d["scene.peg_radius"]
    off = (d["ledge.x"] - s["peg.x"], d["ledge.y"] - s["peg.y"])
    down = d["ledge.z"] - d["scene.peg_top"]  # ledge centre above the peg top: 10 mm on it
    ok = max(abs(off[0]), abs(off[1])) < clearance + TOL and down < 0.006
    return Truth(ok, f"hole {1e3 * off[0]:+.1f}/{1e3 * off[1]:+.1f} mm off the peg "
                     f"(clearance {1e3 * clearance:.1f}), ledge {1e3 * down:.1f} mm over its top "
                     f"(5 when over it, 10 on it)")


def _slot_truth(trace: StepTrace, d: dict[str, float], clearance_mm: float) -> Truth:
    s = trace.start
    bottom = 0.18 + d["ledge.z"] - s["ledge.z"]  # the block's bottom, world z (starts at 0.18 m)
    floor = d["scene.slot_top"] - 0.03
    across = d["ledge.y"] - d["scene.slot_y"]
    along = (d["ledge.x"] - s["ledge.x"]) * 1e3
    inside = abs(across) <= 0.5e-3 * clearance_mm + TOL
    ok = inside and abs(bottom - floor) < 0.002 and abs(along - 40.0) < 3.0
    return Truth(ok, f"block {1e3 * across:+.2f} mm off the slot's centre line (half clearance "
                     f"{clearance_mm / 2:.2f}), {1e3 * (bottom - floor):+.1f} mm above the "
                     f"floor, {along:.1f} of 40 mm along")


def truth(task: str, trace: StepTrace, d: dict[str, float], params: dict[str, float]) -> Truth:
    """Whether the practice step's task was physically done, from its end diagnostics `d`."""
    if task in ("screw", "screw_both", "into_thread", "thread_hold", "small_turns"):
        return _screw_truth(task, d)
    if task == "transport":
        return _transport_truth(trace, d)
    if task == "grind":
        return _grind_truth(trace)
    if task == "hole_search":
        return _hole_truth(trace, d)
    if task == "slot":
        return _slot_truth(trace, d, params.get("slot_clearance_mm", 0.6))
    raise ValueError(f"no ground truth for task {task!r}")


def run_with_truth(skill: str | Path, seed: int = 0, settings: dict[str, float] | None = None,
                   practice: int | None = None, scenario: str | None = None,
                   watch: Callable[[Any, Any], None] | None = None,
                   ) -> tuple[Any, list[Truth]]:
    """Run a skill as `skilllang run` does and judge every practice step by the cell;
    `watch(cell, progress)` is called every cycle."""
    import dataclasses

    from skilllang.cell import load_scenario
    from skilllang.cli.run_commands import new_cell
    from skilllang.compile import compile_file
    from skilllang.runtime import RunOptions, fuzzy_laws, run_program

    path = Path(skill) if str(skill).endswith(".skill") else ROOT / "skills" / f"{skill}.skill"
    program = compile_file(path)
    scene = load_scenario(scenario or program.scenario or "default")
    scene = dataclasses.replace(scene, params={**scene.params, **(settings or {})})
    cell = new_cell()
    try:
        probe = Probe(cell, watch)
        result = run_program(program, cell, scene,
                             RunOptions(practice=practice, seed=seed, progress_every=1),
                             fuzzy_laws(program), None, probe)
    finally:
        cell.close()
    truths = [truth(step.task, probe.steps.get(step.index, StepTrace()), step.diagnostics,
                    scene.params) for step in result.practice]
    return result, truths


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("skill")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], dest="settings")
    parser.add_argument("--practice", type=int)
    parser.add_argument("--scenario")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    settings = {k: float(v) for k, v in (s.split("=", 1) for s in args.settings)}
    result, truths = run_with_truth(args.skill, args.seed, settings, args.practice,
                                    args.scenario)
    rows = [{"step": p.index, "task": p.task, "reported": p.success, "true": t.done,
             "cause": p.cause, "truth": t.why} for p, t in zip(result.practice, truths,
                                                               strict=True)]
    if args.json:
        print(json.dumps({"skill": args.skill, "seed": args.seed, "settings": settings,
                          "steps": rows}))
    else:
        for r in rows:
            flag = "" if r["reported"] == r["true"] else (
                "  FALSE SUCCESS" if r["reported"] else "  FALSE FAILURE")
            print(f"step {r['step']} {r['task']}: reported {r['reported']}, true {r['true']}"
                  f"{flag}\n    {r['truth']}" + (f"\n    cause: {r['cause']}" if r["cause"]
                                                   else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
