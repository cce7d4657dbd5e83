"""Results of practice steps and runs: force-error statistics, the JSON shape and the table."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skilllang.compile.program import AXES


@dataclass
class ForceStats:
    """Running mean-square and peak of a force error along the sensor axes x, y, z."""

    n: int = 0
    sumsq: np.ndarray = field(default_factory=lambda: np.zeros(3))
    peak: np.ndarray = field(default_factory=lambda: np.zeros(3))
    total: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def add(self, error: np.ndarray) -> None:
        e = np.asarray(error[:3], dtype=float)
        self.n += 1
        self.sumsq += e * e
        self.total += e
        np.maximum(self.peak, np.abs(e), out=self.peak)

    def merge(self, other: ForceStats) -> ForceStats:
        return ForceStats(self.n + other.n, self.sumsq + other.sumsq,
                          np.maximum(self.peak, other.peak), self.total + other.total)

    def mean(self) -> dict[str, float]:
        m = self.total / max(self.n, 1)
        return {a: float(m[i]) for i, a in enumerate(AXES)}

    def mse(self) -> dict[str, float]:
        m = self.sumsq / max(self.n, 1)
        return {a: float(m[i]) for i, a in enumerate(AXES)}

    def rms(self) -> dict[str, float]:
        return {a: float(np.sqrt(v)) for a, v in self.mse().items()}

    def peaks(self) -> dict[str, float]:
        return {a: float(self.peak[i]) for i, a in enumerate(AXES)}


@dataclass(frozen=True)
class Event:
    time: float
    label: str
    message: str
    arm: str | None = None


@dataclass
class PracticeResult:
    """One practice step: how it ended and how well the forces were kept."""

    index: int
    stage: str
    task: str
    success: bool = False
    cause: str | None = None  # why it failed or was aborted, naming the phase
    interrupted: bool = False  # stopped by the user (Ctrl-C), not by the task or the cell
    phase: str = ""  # the phase it ended in
    phase_source: str | None = None  # where that phase is written, `path:line:col` (if known)
    regrasps: int = 0
    regrasp_cycles: int = 0  # cycles of an arm re-grasping (per arm): not in the force statistics
    sim_time_s: float = 0.0
    cycles: int = 0
    arms: tuple[str, ...] = ()  # the arms whose errors make the headline figures
    force: dict[str, ForceStats] = field(default_factory=dict)  # per arm
    phases: dict[str, ForceStats] = field(default_factory=dict)  # per phase, over `arms`
    events: list[Event] = field(default_factory=list)
    diagnostics: dict[str, float] = field(default_factory=dict)  # the cell's ground truth at end

    def pooled(self) -> ForceStats:
        """The force error over the headline arms."""
        out = ForceStats()
        for arm in self.arms:
            if arm in self.force:
                out = out.merge(self.force[arm])
        return out

    def counted(self) -> dict[str, ForceStats]:
        """Each arm's force error, for the arms a phase named (an arm no phase names has no
        desired force, and a mean over no cycles is no error of 0)."""
        return {a: s for a, s in self.force.items() if s.n > 0}

    def to_dict(self) -> dict[str, object]:
        pooled = self.pooled()
        return {
            "index": self.index,
            "stage": self.stage,
            "task": self.task,
            "arms": list(self.arms),  # whose force errors the figures pool
            "success": self.success,
            "cause": self.cause,
            "interrupted": self.interrupted,
            "phase": self.phase,
            "phase_source": self.phase_source,
            "regrasps": self.regrasps,
            "sim_time_s": round(self.sim_time_s, 6),
            "cycles": self.cycles,
            "regrasp_cycles": self.regrasp_cycles,
            "rms_force_error_n": pooled.rms(),
            "peak_force_error_n": pooled.peaks(),
            "mse_force_n2": pooled.mse(),
            "per_arm": {
                a: {"rms_force_error_n": s.rms(), "peak_force_error_n": s.peaks()}
                for a, s in self.counted().items()
            },
            "phases": {p: {"rms_force_error_n": s.rms(), "mean_force_error_n": s.mean(),
                           "peak_force_error_n": s.peaks(), "cycles": s.n}
                       for p, s in self.phases.items()},
            "events": [
                {"time": round(e.time, 6), "label": e.label, "message": e.message, "arm": e.arm}
                for e in self.events
            ],
            "diagnostics": self.diagnostics,
        }


@dataclass
class RunResult:
    """A whole run: its practice steps, the recording and where the vertices went."""

    skill: str
    scenario: str
    seed: int
    controller: str  # "fuzzy", "pid" or "none"
    practice: list[PracticeResult] = field(default_factory=list)
    recording: str | None = None
    vertices_saved: str | None = None
    completed_vertices: dict[str, np.ndarray] | None = None  # after the last completed step
    # the practice plan up to that step, each step with its MSE per "arm.axis" (a loaded run's
    # history first): the progress `--save` records (plan.progress_record)
    completed_steps: list[tuple[Any, Mapping[str, float]]] = field(default_factory=list)
    resumed_after: int = 0  # practice steps an earlier run completed before this one (--load)
    wall_time_s: float = 0.0
    physics_steps: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return bool(self.practice) and all(p.success for p in self.practice)

    @property
    def cause(self) -> str | None:
        return next((p.cause for p in self.practice if not p.success), None)

    @property
    def interrupted(self) -> bool:
        return any(p.interrupted for p in self.practice)

    def to_dict(self) -> dict[str, object]:
        return {
            "skill": self.skill,
            "scenario": self.scenario,
            "seed": self.seed,
            "controller": self.controller,
            "success": self.success,
            "cause": self.cause,
            "interrupted": self.interrupted,
            "recording": self.recording,
            "vertices_saved": self.vertices_saved,
            "resumed_after": self.resumed_after,
            "wall_time_s": round(self.wall_time_s, 3),
            "physics_steps": self.physics_steps,
            "notes": list(self.notes),
            "practice": [p.to_dict() for p in self.practice],
        }


def _fmt3(values: dict[str, float]) -> str:
    return " ".join(f"{values[a]:6.2f}" for a in AXES)


def summary_table(result: RunResult | Mapping[str, Any]) -> str:
    """The per-practice-step table printed at the end of a run; from the run or from its
    `to_dict()` (as a recording keeps it, for `skilllang inspect`)."""
    doc = result.to_dict() if isinstance(result, RunResult) else result
    head = (f"{'step':>4} {'stage':<18} {'ok':<3} {'sim s':>7} {'regr':>4}  "
            f"{'RMS err x/y/z N':^20}  {'peak err x/y/z N':^20}")
    after = doc.get("resumed_after") or 0  # a recording made before it existed has none
    resumed = f", after {after} loaded practice step{'s' * (after != 1)}" if after else ""
    lines = [f"{doc['skill']} on {doc['scenario']} (seed {doc['seed']}, {doc['controller']}"
             f"{resumed})", head.rstrip(), "-" * len(head)]
    steps: list[Mapping[str, Any]] = list(doc["practice"])
    for p in steps:
        lines.append(
            f"{p['index']:>4} {p['stage'][:18]:<18} {'yes' if p['success'] else 'NO':<3} "
            f"{p['sim_time_s']:7.2f} {p['regrasps']:>4}  {_fmt3(p['rms_force_error_n'])}  "
            f"{_fmt3(p['peak_force_error_n'])}"
        )
    left_out = sum(p["regrasp_cycles"] for p in steps)
    if left_out:
        lines.append(f"force errors over the force-controlled cycles: {left_out} cycles of "
                     "re-grasping (fingers open) left out")
    for p in steps:
        if p["cause"]:
            lines.append(f"step {p['index']} {'stopped' if p['interrupted'] else 'failed'}: "
                         f"{p['cause']}")
    return "\n".join(lines)


def side_by_side(left: str, right: str, gap: int = 4, columns: int | None = None) -> str:
    """Two text blocks next to each other (for `compare`), or one above the other (a blank line
    between) when together they are wider than `columns`."""
    a, b = left.splitlines(), right.splitlines()
    width = max((len(s) for s in a), default=0)
    if columns is not None and width + gap + max((len(s) for s in b), default=0) > columns:
        return left.rstrip("\n") + "\n\n" + right.rstrip("\n")
    n = max(len(a), len(b))
    a += [""] * (n - len(a))
    b += [""] * (n - len(b))
    return "\n".join(f"{x:<{width}}{' ' * gap}{y}".rstrip() for x, y in zip(a, b, strict=True))


def step_summaries(results: Sequence[RunResult]) -> list[dict[str, Any]]:
    """Each practice step over the seeds that ran it (the learning curve of a sweep): how many
    succeeded, and the mean and worst of their RMS force errors per axis."""
    out: list[dict[str, Any]] = []
    for k in range(max((len(r.practice) for r in results), default=0)):
        docs = [r.practice[k].to_dict() for r in results if len(r.practice) > k]
        rms = [d["rms_force_error_n"] for d in docs]
        out.append({
            # the plan's own step number: a sweep --load's steps go on from the saved run's
            "index": docs[0]["index"], "stage": docs[0]["stage"], "seeds": len(docs),
            "succeeded": sum(bool(d["success"]) for d in docs),
            "mean_rms_force_error_n": {a: sum(x[a] for x in rms) / len(rms) for a in "xyz"},
            "worst_rms_force_error_n": {a: max(x[a] for x in rms) for a in "xyz"},
        })
    return out
