"""Cell overhead: the screwing scene stepped by the cell against a bare stepSimulation loop."""

# 10 simulated seconds with scripted corrections, against the bare loop of the same loaded scene
# for the same number of steps; prints both wall times, the ratio (target <= 1.3) and the
# real-time factor (target >= 10); the last line is one JSON object. The ratio is the median of
# the rounds' ratios, each round timing the cell and then the bare loop back to back, so a change
# of machine load between rounds cancels in that round's ratio (as bench_controller does);
# the ratio of the best times of all rounds is printed too. The command-stream floor replays the
# cell's own PyBullet commands (joint torques, thread forces, steps) with nothing in between.
# Run: .venv/bin/python benchmarks/bench_cell.py

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import pybullet as pb

from skilllang.cell import PyBulletCell, load_scenario

SIM_SECONDS = 10.0
SEED = 0
ROUNDS = 5


def scripted_run(cell: PyBulletCell, cycles: int, instrument: bool = False) -> dict[str, float]:
    """Approach, then hold about -5 N while turning the wrist back and forth. Returns the wall
    time of the loop; with `instrument`, also the parts spent in stepSimulation and in the
    thread coupling (the timers cost a little themselves, so the headline run has none)."""
    spent = {"physics": 0.0, "thread": 0.0}
    real_step = pb.stepSimulation
    coupling = cell._scene.coupling if cell._scene is not None else None
    if instrument:
        def timed_step(*args: object, **kwargs: object) -> None:
            t = time.perf_counter()
            real_step(*args, **kwargs)
            spent["physics"] += time.perf_counter() - t

        pb.stepSimulation = timed_step  # type: ignore[assignment]
        if coupling is not None:
            apply = coupling.apply

            def timed_apply() -> None:
                t = time.perf_counter()
                apply()
                spent["thread"] += time.perf_counter() - t

            coupling.apply = timed_apply  # type: ignore[method-assign]
    arm = "bolt_hand"
    try:
        t0 = time.perf_counter()
        for k in range(cycles):
            s = cell.state(arm)
            contact = s.wrench[2] < -1.0 or k > cycles // 4
            dz = float(np.clip(2e-4 * (s.wrench[2] + 5.0), -3e-4, 3e-4)) if contact else 2e-4
            dth = 0.02 * np.radians(60.0) * np.sign(np.sin(2 * np.pi * k / 150)) if contact else 0.0
            cell.command(arm, np.array([0.0, 0.0, dz]), np.array([0.0, 0.0, dth]))
            cell.command("nut_hand", np.zeros(3), np.zeros(3))
            cell.step()
        spent["wall"] = time.perf_counter() - t0
    finally:
        pb.stepSimulation = real_step  # type: ignore[assignment]
    return spent


COMMANDS = ("setJointMotorControlArray", "applyExternalForce", "applyExternalTorque",
            "stepSimulation")
QUERIES = ("getJointStates", "getJointState", "getBasePositionAndOrientation",
           "getBaseVelocity", "getLinkState", "getLinkStates")


def record_commands(cell: PyBulletCell, cycles: int,
                    names: tuple[str, ...] = COMMANDS) -> list[tuple[str, tuple, dict]]:
    """The stream of PyBullet calls named `names` that a scripted run makes."""
    stream: list[tuple[str, tuple, dict]] = []
    real = {n: getattr(pb, n) for n in names}

    def recorder(name: str) -> Callable[..., object]:
        def call(*args: object, **kwargs: object) -> object:
            stream.append((name, args, kwargs))
            return real[name](*args, **kwargs)
        return call

    for name in names:
        setattr(pb, name, recorder(name))
    try:
        scripted_run(cell, cycles)
    finally:
        for name, fn in real.items():
            setattr(pb, name, fn)
    return stream


def replay(stream: list[tuple[str, tuple, dict]]) -> float:
    """Send a recorded command stream again, with nothing in between: what the cell would cost
    if reading the state and computing the next command were free."""
    calls = [(getattr(pb, n), a, k) for n, a, k in stream]
    t0 = time.perf_counter()
    for fn, args, kwargs in calls:
        fn(*args, **kwargs)
    return time.perf_counter() - t0


def bare_run(cell: PyBulletCell, steps: int) -> float:
    c = cell.client
    t0 = time.perf_counter()
    for _ in range(steps):
        pb.stepSimulation(physicsClientId=c)
    return time.perf_counter() - t0


def main() -> int:
    scenario = load_scenario("default")
    cell = PyBulletCell()
    try:
        cycles = int(round(SIM_SECONDS / cell.control_period))
        # Interleaved rounds: the machine is shared; the best time is the cost, and each
        # round's ratio compares two loops run under the same load.
        t_cell, t_bare, parts, ratios = np.inf, np.inf, {}, []
        for _ in range(ROUNDS):
            cell.reset(scenario, SEED)
            c = scripted_run(cell, cycles)["wall"]
            steps = cell.physics_steps()
            cell.reset(scenario, SEED)  # the same loaded scene, stepped bare
            b = bare_run(cell, steps)
            t_cell, t_bare = min(t_cell, c), min(t_bare, b)
            ratios.append(c / b)
            cell.reset(scenario, SEED)
            run = scripted_run(cell, cycles, instrument=True)
            if not parts or run["wall"] < parts["wall"]:
                parts = run
        # The floor of any cell that computes its commands between physics steps: its own
        # command stream alone, replayed against the bare loop of the same scene.
        cell.reset(scenario, SEED)
        stream = record_commands(cell, cycles)
        cell.reset(scenario, SEED)
        with_reads = record_commands(cell, cycles, COMMANDS + QUERIES)
        floors, read_floors = [], []
        for _ in range(ROUNDS):
            for calls, out in ((stream, floors), (with_reads, read_floors)):
                cell.reset(scenario, SEED)
                r = replay(calls)
                cell.reset(scenario, SEED)
                out.append(r / bare_run(cell, steps))
    finally:
        cell.close()
    floor, read_floor = statistics.median(floors), statistics.median(read_floors)
    reads = sum(1 for n, _, _ in with_reads if n in QUERIES)
    ratio = statistics.median(ratios)
    t_thread, t_physics = parts["thread"], parts["physics"]
    python = max(parts["wall"] - t_thread - t_physics, 0.0)
    rtf = SIM_SECONDS / t_cell
    print(f"physics steps        {steps} ({cycles} control cycles of {cell.control_period} s)")
    print(f"bare stepSimulation  {t_bare:.3f} s")
    print(f"cell (scripted)      {t_cell:.3f} s")
    print(f"  instrumented run   {parts['wall']:.3f} s = stepSimulation {t_physics:.3f} s"
          f" + thread coupling {t_thread:.3f} s + cell Python {python:.3f} s")
    print(f"overhead vs bare     {ratio:.2f}x (target <= 1.3x; median of {ROUNDS} rounds' "
          f"ratios {min(ratios):.2f}-{max(ratios):.2f}x, best times {t_cell / t_bare:.2f}x); "
          f"the cell's own Python is {python / t_bare:.2f}x the bare loop, its physics "
          f"{t_physics / t_bare:.2f}x")
    print(f"command-stream floor {floor:.2f}x the bare loop: the cell's own torque and force "
          f"commands and steps replayed with nothing in between (median of {ROUNDS} rounds, "
          f"{min(floors):.2f}-{max(floors):.2f}x); with its {reads / steps:.1f} state reads "
          f"per physics step too {read_floor:.2f}x ({min(read_floors):.2f}-"
          f"{max(read_floors):.2f}x)")
    print(f"real-time factor     {rtf:.1f}x (target >= 10x)")
    print(json.dumps({
        "overhead_vs_bare": round(ratio, 3),
        "overhead_best_times": round(t_cell / t_bare, 3),
        "overhead_rounds": [round(r, 3) for r in ratios],
        "cell_python_vs_bare": round(python / t_bare, 3),
        "cell_physics_vs_bare": round(t_physics / t_bare, 3),
        "realtime_factor": round(rtf, 2),
        "command_stream_floor_vs_bare": round(floor, 3),
        "command_and_read_floor_vs_bare": round(read_floor, 3),
        "bare_seconds": round(t_bare, 4),
        "cell_seconds": round(t_cell, 4),
        "thread_seconds": round(t_thread, 4),
        "physics_steps": steps,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
