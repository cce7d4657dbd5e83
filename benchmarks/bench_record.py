"""Recording overhead: Recorder.log_cycle per cycle and the per-step flush, against a bare
PyBullet loop of the same cell (two arms, 5 physics steps per 20 ms cycle) measured in this run.

Usage: .venv/bin/python benchmarks/bench_record.py [--cycles N] [--steps S] [--pose-every N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as pb

from skilllang.cell.api import BodyPose
from skilllang.record import ArmFrame, CycleFrame, Recorder, Surface

ROOT = Path(__file__).resolve().parent.parent
ARMS = ("bolt_hand", "nut_hand")
N_BODIES = 30
PHYSICS_STEPS_PER_CYCLE = 5


def bare_physics_per_cycle(cycles: int) -> float:
    """Seconds per control cycle of stepping two arms, nothing else."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setTimeStep(1 / 250, physicsClientId=client)
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        for y in (-0.25, 0.25):
            pb.loadURDF(
                str(ROOT / "robots" / "puma260_gripper.urdf"),
                basePosition=[0, y, 0.55],
                useFixedBase=True,
                physicsClientId=client,
            )
        start = time.perf_counter()
        for _ in range(cycles):
            for _ in range(PHYSICS_STEPS_PER_CYCLE):
                pb.stepSimulation(physicsClientId=client)
        return (time.perf_counter() - start) / cycles
    finally:
        pb.disconnect(client)


def make_frame(k: int, cycles: int, practice: int, rng: np.random.Generator) -> CycleFrame:
    """Fresh arrays per cycle, as the interpreter builds them (4 controllers per arm)."""
    arms = {
        arm: ArmFrame(
            wrench=rng.normal(size=6),
            desired=np.zeros(6),
            error=rng.normal(size=6),
            tool_position=rng.normal(size=3),
            wrist_angle=0.01 * k,
            outputs={f"{arm}_{c}": 1e-4 * k for c in ("x", "y", "z", "rot")},
        )
        for arm in ARMS
    }
    poses = {
        f"body{b}": BodyPose(rng.normal(size=3), np.array([0.0, 0.0, 0.0, 1.0]))
        for b in range(N_BODIES)
    }
    return CycleFrame(0.02 * k, practice, k * 4 // cycles, "phase", arms, poses)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=1500, help="cycles per practice step")
    ap.add_argument("--steps", type=int, default=4, help="practice steps")
    ap.add_argument("--pose-every", type=int, default=1, help="keep body poses every N cycles")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    x, y = np.linspace(-10, 10, 41), np.linspace(-10, 10, 41)
    surface = Surface("bolt_hand_z", "ForceErr", "Drift", x, y, np.outer(y, x) * 1e-5, "m")

    bare = bare_physics_per_cycle(args.cycles)
    cycle_time = flush_time = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        rec = Recorder(path, {"bench": True}, pose_every=args.pose_every)
        for p in range(args.steps):
            for k in range(args.cycles):
                frame = make_frame(k, args.cycles, p, rng)  # hot in cache, as in a run
                t0 = time.perf_counter()
                rec.log_cycle(frame)
                cycle_time += time.perf_counter() - t0
            t1 = time.perf_counter()
            rec.end_practice(p, {"success": True}, {"bolt_hand.z": 1.0}, [surface])
            flush_time += time.perf_counter() - t1
        t3 = time.perf_counter()
        rec.close()
        close_time = time.perf_counter() - t3
        size = path.stat().st_size
    n = args.cycles * args.steps
    per_cycle = cycle_time / n
    amortised = (cycle_time + flush_time + close_time) / n
    print(f"bare physics loop {bare * 1e6:9.1f} us/cycle (reference, this run)")
    print(f"log_cycle         {per_cycle * 1e6:9.1f} us/cycle  ({per_cycle / bare:.3f}x ref)")
    print(f"end_practice      {flush_time / args.steps * 1e3:9.1f} ms/step of {args.cycles}")
    print(f"close             {close_time * 1e3:9.1f} ms")
    print(f"amortised         {amortised * 1e6:9.1f} us/cycle  ({amortised / bare:.3f}x ref)")
    print(f"file size         {size / 1e6:9.2f} MB for {n} cycles, {N_BODIES} bodies")


if __name__ == "__main__":
    main()
