"""The interpreter: runs a compiled task on a Cell one control cycle at a time, over practice steps.

Per cycle, in the order of method.md section 4: read the inputs; check safety and guards on them
(they are the result of the previous `Cell.step`); evaluate the active controllers and command
their corrections on top of the phase's nominal motion; update the vertices of the learning
controllers with this cycle's error on the previous cycle's inputs (the learner buffers this
cycle's inputs); record; `Cell.step()`.
"""

from __future__ import annotations

import math
import time as wallclock
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from skilllang.cell.api import CLOCKWISE, ArmState, BodyPose, Cell, Scenario, VisualShape
from skilllang.compile.program import (
    NON_LEARNING_PHASES,
    ControllerSpec,
    Guard,
    Phase,
    Program,
    Task,
    describe_phase,
)
from skilllang.record.frames import ArmFrame, CycleFrame, Surface
from skilllang.runtime.guards import GuardMonitor, stalled
from skilllang.runtime.laws import ControlLaw, FuzzyLaw, learned_vertices
from skilllang.runtime.motion import (
    AdvanceCheck,
    near_wrist_limit,
    spiral_increment,
    spiral_radius,
    straight_increment,
)
from skilllang.runtime.plan import (
    SETTLED_FALL,
    PlannedStep,
    experience,
    learning_error,
    next_step,
    practice_goal,
    settled,
)
from skilllang.runtime.signals import ArmReading, desired_wrench, non_finite, read_signal
from skilllang.runtime.summary import Event, ForceStats, PracticeResult, RunResult

AXIS = {"x": 0, "y": 1, "z": 2}


class RecorderLike(Protocol):
    """What the interpreter needs of `skilllang.record.Recorder`."""

    def log_scene(self, shapes: list[VisualShape]) -> None: ...
    def log_cycle(self, frame: CycleFrame) -> None: ...
    def log_event(self, time: float, practice: int, label: str, message: str,
                  arm: str | None = None, level: str | None = None,
                  phase_index: int | None = None) -> None: ...
    def log_phase(self, time: float, practice: int, phase_index: int, phase: str) -> None: ...
    def end_practice(self, practice: int, summary: dict[str, object],
                     mse_force: dict[str, float], surfaces: list[Surface]) -> None: ...


@dataclass(frozen=True)
class RunOptions:
    """How to run; every default is documented in docs/running.md."""

    practice: int | None = None  # practice steps; None = the curriculum, then the main task once
    # the steps an earlier run completed (a loaded vertex file's progress, plan.restore_history):
    # this run continues the plan and the rate schedules after them; `practice` counts the
    # steps it adds (None: what is left of the default plan, or one more main step)
    history: tuple[tuple[PlannedStep, Mapping[str, float]], ...] = ()
    seed: int = 0  # every practice step resets the cell with this same seed (same task instance)
    max_phase_time: float = 60.0  # s: time-out of a phase that has no time-out guard of its own
    jam_window: float = 1.0  # s: window of the screwing stall detector
    jam_ratio: float = 0.25  # the wrist must achieve this share of the commanded turn
    advance_ratio: float = 0.5  # screw_in with a pitch: advance per turn >= this * pitch
    gripper_time: float = 0.2  # s to wait for a gripper to open or close
    regrasp_lift: float = 0.006  # m the open hand backs off along -Z while it turns back
    progress_every: int = 10  # cycles between progress callbacks
    learn: bool = True  # False: never update vertices (baselines, replays)
    # polled at the start of every control cycle: True ends the step as an interruption there,
    # where no state is half-updated (a signal handler only sets a flag)
    stop_requested: Callable[[], bool] | None = None


@dataclass(frozen=True)
class Progress:
    practice: int
    stage: str
    phase: str
    time: float
    force_error: tuple[float, float, float]  # N, x/y/z, RMS over the headline arms


class RunAborted(Exception):
    """A practice step ended without success: a fail guard, a safety stop or a time-out."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during `run_program`, raised after the interrupted step was closed out (arms
    stopped, abort event and step summary recorded); `result` is the run so far. A
    KeyboardInterrupt, so loops over runs (PID tuning, scripts) stop too."""

    def __init__(self, result: RunResult) -> None:
        super().__init__(result.cause or "interrupted by the user")
        self.result = result


@dataclass
class _Regrasp:
    """Re-grasp state of one screwing arm: turn -> open -> back -> close -> turn."""

    mode: str = "turn"
    cycles: int = 0
    back_left: float = 0.0
    back_dir: float = -CLOCKWISE  # the direction the open hand turns back in
    count: int = 0
    quiet: int = 0  # cycles left in which the guards still ignore the re-grasp's transient
    released_at: np.ndarray | None = None  # tool position where the hand let go of the part
    # the same point in the tool frame of the hand that held the other part then (its name)
    released_on: tuple[str, np.ndarray] | None = None
    advance: AdvanceCheck | None = None  # the thread check, for a screw_in with a pitch


@dataclass
class _ArmTrack:
    """Per-arm bookkeeping over a practice step and a phase."""

    drift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drift_rotation: float = 0.0
    phase_start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: float = 0.0
    last_wrist: float = 0.0
    expect_holding: bool = False
    lost_at_reset: bool = False  # the cell closed the gripper on a part that slipped out at once
    # |F| of the last 0.5 s of cycles: a lost part's message says what load it was under
    recent_force: deque[float] = field(default_factory=lambda: deque(maxlen=25))
    turn_wrist: float | None = None  # wrist angle at the last screwing cycle (its velocity)


def headline_arms(program: Program, arms: tuple[str, ...]) -> tuple[str, ...]:
    """The arms whose force errors make the summary: those the controllers drive (else all)."""
    driven = {s.output.arm for s in program.controllers.values()}
    return tuple(a for a in arms if a in driven) or arms


def output_error(spec: ControllerSpec, reading: ArmReading) -> tuple[float, float]:
    """The error a controller's output axis corrects, and the drift along it."""
    out = spec.output
    if out.motion == "rotate":
        return float(reading.error[5]), reading.drift_rotation
    i = AXIS[out.axis]
    return float(reading.error[i]), float(reading.drift[i])


def control_surface(law: FuzzyLaw, at: np.ndarray, n: int = 21) -> Surface:
    """Fig. 4b: the controller's output over its first two inputs, the others at `at`; a
    one-input controller gives its output curve (a Surface with one y value)."""
    spec = law.spec
    unit = "m" if spec.output.motion == "translate" else "rad"
    c = law.controller
    if len(spec.inputs) < 2:
        p = c.partitions[0]
        gx = np.linspace(p.lo, p.hi, n)
        z = c.evaluate_batch(gx[:, None])[None, :]
        return Surface(controller=spec.name, x_name=spec.inputs[0].name, y_name="",
                       x=gx, y=np.zeros(1), z=z, unit=unit)
    gx, gy, z = c.surface((0, 1), at, n)
    return Surface(
        controller=spec.name,
        x_name=spec.inputs[0].name,
        y_name=spec.inputs[1].name,
        x=gx,
        y=gy,
        z=z.T,  # controller.surface is indexed [x, y]; Surface wants [y, x]
        unit=unit,
    )


class PracticeStep:
    """One practice step of one task on a freshly reset cell."""

    def __init__(
        self,
        program: Program,
        task: Task,
        planned: PlannedStep,
        cell: Cell,
        laws: dict[str, ControlLaw],
        options: RunOptions,
        recorder: RecorderLike | None,
        on_progress: Callable[[Progress], None] | None,
    ) -> None:
        self.program = program
        self.task = task
        self.planned = planned
        self.cell = cell
        self.laws = laws
        self.options = options
        self.recorder = recorder
        self.on_progress = on_progress
        self.dt = float(cell.control_period)
        self.learning = set(planned.learn) if options.learn else set()
        self.result = PracticeResult(planned.index, planned.stage, task.name,
                                     arms=headline_arms(program, tuple(cell.arms)))
        self.result.force = {a: ForceStats() for a in cell.arms}
        self.track = {a: _ArmTrack() for a in cell.arms}
        # the thread checks of a screw_in's hands that still held their parts at its end: the
        # next screw_in (same pitch) goes on with them, as the hand goes on turning the part
        self._thread_checks: dict[str, AdvanceCheck] = {}
        self._regrasp: dict[str, _Regrasp] = {}
        self.input_sums: dict[str, np.ndarray] = {}
        self.input_counts: dict[str, int] = {}
        self.experience: dict[str, int] = {}
        self.phase: Phase | None = None  # the phase running (None before the first, after the last)
        self.phase_index: int | None = None  # its index in the task

    # -- helpers -----------------------------------------------------------------------------

    def _event(self, label: str, message: str, arm: str | None = None) -> None:
        t = self.cell.time()
        self.result.events.append(Event(t, label, message, arm))
        if self.recorder is not None:
            self.recorder.log_event(t, self.planned.index, label, message, arm,
                                    phase_index=self.phase_index)

    def _abort(self, phase: Phase, event: str, cause: str, arm: str | None = None) -> RunAborted:
        """Log the `abort` event and make the step's cause, both naming the phase and where it
        is written (describe_phase): the caller raises it."""
        where = describe_phase(phase)
        self._event("abort", f"{where}: {event}", arm)
        return RunAborted(f"{where}: {cause}")

    def _begin_laws(self, phase: Phase) -> None:
        for name in phase.controllers:
            law = self.laws.get(name)
            if law is not None:
                law.begin_practice(self.experience[name])

    def _readings(self, phase: Phase, states: dict[str, ArmState]) -> dict[str, ArmReading]:
        out = {}
        for arm, st in states.items():
            tr = self.track[arm]
            if st.gripper_closed:
                # rotation counts only what the closed hand turns (the part turns with it)
                tr.rotation += st.wrist_angle - tr.last_wrist
            tr.last_wrist = st.wrist_angle
            out[arm] = ArmReading(
                state=st,
                desired=desired_wrench(arm, phase.desired_force, phase.desired_torque),
                drift=tr.drift,
                drift_rotation=tr.drift_rotation,
                travel=float(np.linalg.norm(st.tool_position - tr.phase_start)),
                rotation=tr.rotation,
            )
        return out

    def _safety(self, phase: Phase, states: dict[str, ArmState],
                readings: dict[str, ArmReading]) -> tuple[str, str | None] | None:
        """Why the arms must stop now, and which arm it is about (None: no one arm)."""
        bad = non_finite(readings)
        if bad is not None:
            return f"non-finite value in the {bad}", None
        lim = self.cell.safety
        for arm, st in states.items():
            f = float(np.linalg.norm(st.wrench[:3]))
            m = float(np.linalg.norm(st.wrench[3:]))
            recent = self.track[arm].recent_force
            recent.append(f)
            if f > lim.max_force:
                got, limit = over_limit(f, lim.max_force, 1)
                return f"force limit: {arm} |F| = {got} N > {limit} N", arm
            if m > lim.max_torque:
                got, limit = over_limit(m, lim.max_torque, 3)
                return f"torque limit: {arm} |M| = {got} N*m > {limit} N*m", arm
            if self.track[arm].expect_holding and not st.holding:
                if self.track[arm].lost_at_reset:
                    return (f"lost part: {arm} dropped its part before the first cycle, while "
                            "the cell settled after reset (its grip cannot hold the part)"), arm
                return (f"lost part: {arm} no longer holds its part (its wrist read up to "
                        f"{max(recent):.1f} N in the last {len(recent) * self.dt:.1f} s)"), arm
        return None

    def _over_speed(self, arm: str, nominal: tuple[np.ndarray, np.ndarray, str] | None,
                    corr_t: np.ndarray, corr_r: np.ndarray,
                    outputs: dict[str, float]) -> str | None:
        """Why this cycle's commanded tool motion of `arm` is over the cell's monitored speed
        (naming what asked for it), or None. Nominal motion in another frame than the tool's
        adds its length: an upper bound, as the two are not in one frame."""
        lim, dt = self.cell.safety, self.dt
        tr_n, rot_n, frame = nominal if nominal is not None else (np.zeros(3), np.zeros(3), "")
        # math.hypot: no overflow to inf for a huge (loaded or diverged) output
        if frame == "tool":
            step_t, step_r = math.hypot(*(tr_n + corr_t)), math.hypot(*(rot_n + corr_r))
        else:
            step_t = math.hypot(*tr_n) + math.hypot(*corr_t)
            step_r = math.hypot(*rot_n) + math.hypot(*corr_r)
        if step_t <= lim.max_tool_speed * dt and step_r <= lim.max_tool_turn_speed * dt:
            return None
        turning = step_t <= lim.max_tool_speed * dt
        motion = "rotate" if turning else "translate"
        by = [f"{name} {u * 1e3:.3g} mm" if motion == "translate" else
              f"{name} {math.degrees(u):.3g} deg"
              for name, u in outputs.items() if self.laws[name].spec.output.motion == motion]
        own = math.hypot(*(rot_n if turning else tr_n))
        if own > 0.0:
            by.insert(0, f"the phase's own motion {own * 1e3:.3g} mm" if not turning else
                      f"the phase's own motion {math.degrees(own):.3g} deg")
        if turning:
            return (f"speed limit: {arm} commanded a turn of {math.degrees(step_r):.3g} deg in "
                    f"one cycle ({math.degrees(step_r / dt):.3g} deg/s > "
                    f"{math.degrees(lim.max_tool_turn_speed):.3g} deg/s), by "
                    f"{', '.join(by) or 'nothing named'}")
        return (f"speed limit: {arm} commanded {step_t * 1e3:.3g} mm in one cycle "
                f"({step_t / dt:.3g} m/s > {lim.max_tool_speed:.3g} m/s), by "
                f"{', '.join(by) or 'nothing named'}")

    # -- the step ----------------------------------------------------------------------------

    def run(self, scenario: Scenario, seed: int, experience: dict[str, int]) -> PracticeResult:
        self.experience = experience
        cell = self.cell
        cell.reset(scenario, seed)
        for arm in cell.arms:
            st = cell.state(arm)
            # reset closes a gripper only on a part it hands the arm: closed and not holding,
            # the grasp broke while the cell settled (before, the run went on without the part
            # and failed later for a wrong reason, a spiral that found no hole)
            tr = self.track[arm]
            tr.expect_holding = st.holding or st.gripper_closed
            tr.lost_at_reset = st.gripper_closed and not st.holding
            tr.last_wrist = st.wrist_angle
        for law in self.laws.values():
            law.reset_state()
        try:
            self._run_phases()
            self.result.success = True
        except RunAborted as exc:
            self.result.cause = str(exc)
            cell.stop()
        except KeyboardInterrupt:
            # Ctrl-C: end this step like an abort, so the caller still gets the summary, the
            # recording and the vertices of the steps completed before it
            cell.stop()
            self.result.interrupted = True
            where = (describe_phase(self.phase) if self.phase is not None
                     else f"phase {self.result.phase!r}")
            self.result.cause = f"{where}: interrupted (Ctrl-C or a termination signal)"
            self._event("abort", self.result.cause)
        self.result.sim_time_s = cell.time()
        self.result.diagnostics = {k: float(v) for k, v in cell.diagnostics().items()}
        return self.result

    def _run_phases(self) -> None:
        for index, phase in enumerate(self.task.phases):
            self.phase, self.phase_index = phase, index
            if self.recorder is not None:
                self.recorder.log_phase(self.cell.time(), self.planned.index, index, phase.name)
            self.result.phase = phase.name
            self.result.phase_source = phase.span.where() if phase.span is not None else None
            ended = self._run_phase(index, phase)
            self._thread_checks = {
                arm: rg.advance for arm, rg in self._regrasp.items()
                if phase.kind == "screw_in" and rg.mode == "turn" and rg.advance is not None}
            if ended:
                return  # a terminate guard ended the task with success
        self.phase, self.phase_index = None, None
        self.result.phase, self.result.phase_source = "end", None

    def _run_phase(self, index: int, phase: Phase) -> bool:
        """Run one phase; True when a task terminate guard fired (success)."""
        cell, dt, opts = self.cell, self.dt, self.options
        monitor = GuardMonitor(phase.guards, dt)
        terminate = GuardMonitor(self.task.terminate, dt)
        # only a time-out on its own bounds the phase (`after 1 s and ...` may never hold)
        has_timeout = any(g.kind == "timeout" and not g.also for g in phase.guards)
        for arm in cell.arms:
            tr = self.track[arm]
            st = cell.state(arm)
            tr.phase_start = np.array(st.tool_position, dtype=float)
            tr.rotation = 0.0
            tr.last_wrist = st.wrist_angle
            if phase.kind != "screw_in" or arm not in phase.arms:
                # the wrist's velocity is measured between screwing cycles: across a rotate,
                # a notch_find or a hold it would be their whole turn (a screw_in after a
                # rotate to -146 deg re-grasped at once, turning back into the other limit)
                tr.turn_wrist = None
        self._begin_laws(phase)
        # A hand that goes on turning from one screw_in into the next never let go: its thread
        # check goes on with the same grasp segment (its 0.5 s means), where a new one would
        # start from a single reading (at 0.1 deg of vibration the hand swings +-1 mm about its
        # mean, and a start on a crest read an engaged bolt as not advancing, seeds 21 and 23)
        checks = self._thread_checks if phase.kind == "screw_in" else {}
        pitch = phase.params.get("pitch")
        regrasp = {arm: _Regrasp(advance=carried_check(checks.get(arm), pitch))
                   for arm in phase.arms}
        self._regrasp = regrasp
        jam = {arm: (deque(maxlen=max(2, round(opts.jam_window / dt))),
                     deque(maxlen=max(2, round(opts.jam_window / dt)))) for arm in phase.arms}
        covered = 0.0
        kind, p = phase.kind, phase.params
        offset = np.array([p.get("offset_x", 0.0), p.get("offset_y", 0.0), p.get("offset_z", 0.0)])
        length = float(np.linalg.norm(offset))
        was_busy = False
        duration = phase.params.get("duration")
        if phase.kind in ("open", "close"):
            for arm in phase.arms:
                if phase.kind == "open":
                    cell.open_gripper(arm)
                    self.track[arm].expect_holding = False
                else:
                    cell.close_gripper(arm)
            self._event(phase.kind, f"{phase.kind} gripper of {', '.join(phase.arms)}")
            if duration is None:
                duration = opts.gripper_time
        # a `for D` ends its phase itself: the safety time-out would cut a longer one short
        ends_itself = duration is not None and kind in ("hold", "wait", "open", "close")
        cycle = 0
        # turning phases without re-grasps stop at the wrist's limit, not at their time-out
        wrist = {arm: (cell.state(arm).wrist_angle, 0.0) for arm in phase.arms}  # angle, dir
        while True:
            if opts.stop_requested is not None and opts.stop_requested():
                raise KeyboardInterrupt  # closed out in run(), like a Ctrl-C
            t = cycle * dt
            states = {arm: cell.state(arm) for arm in cell.arms}
            if kind in ("notch_find", "rotate"):
                self._wrist_limit(phase, states, wrist)
            readings = self._readings(phase, states)
            unsafe = self._safety(phase, states, readings)
            if unsafe is not None:
                raise self._abort(phase, unsafe[0], unsafe[0], unsafe[1])

            def read(ref, readings=readings, t=t):
                return read_signal(ref, readings, t)

            busy = kind == "screw_in" and any(r.mode != "turn" or r.quiet > 0
                                              for r in regrasp.values())
            if was_busy and not busy:
                # the re-grasp shook the sensors: restart the impulse windows
                monitor.reset()
                terminate.reset()
            was_busy = busy
            if busy:
                # the guards pause while a hand re-grasps, but not the phase's own time-out:
                # re-grasps one after another (a short `back`) would otherwise run for ever;
                # an `until after` waits for the hands to hold their parts again
                holding = all(r.mode == "turn" for r in regrasp.values())
                over = next((g for g in phase.guards if g.kind == "timeout" and not g.also
                             and (g.outcome == "fail" or holding) and t >= g.value), None)
                if over is not None:
                    return self._guard_fired(phase, over, terminal=False)
            else:
                # a fail guard of the phase wins over the task's terminate (e.g. a torque
                # impulse that, this early in the thread, is a jam and not the seating)
                fired = monitor.check(read, t)
                if fired is not None and fired.outcome == "fail":
                    return self._guard_fired(phase, fired, terminal=False)
                done = terminate.check(read, t)
                if done is not None:
                    return self._guard_fired(phase, done, terminal=True)
                if fired is not None:
                    return self._guard_fired(phase, fired, terminal=False)
            if not has_timeout and not ends_itself and t >= opts.max_phase_time:
                ends = self._timed_out(phase, covered, length)
                raise self._abort(phase, f"time-out after {t:.1f} s",
                                  f"time-out after {t:.1f} s {ends}")
            if ends_itself and t >= duration:
                if phase.kind == "close":
                    for arm in phase.arms:
                        if not states[arm].holding:
                            missed = f"{arm} did not grasp its part"
                            raise self._abort(phase, missed, missed)
                        self.track[arm].expect_holding = True
                return False

            # nominal motion of this phase, per arm: (translation, rotation, frame)
            if kind == "move" and covered >= length and cycle > 0:
                return False
            if kind == "rotate" and covered >= abs(p["angle"]) - 1e-12 and cycle > 0:
                return False
            nominal: dict[str, tuple[np.ndarray, np.ndarray, str]] = {}
            move_step = np.zeros(3)
            if kind == "move":
                move_step, covered = straight_increment(offset, covered, p.get("speed", 0.01) * dt)
            elif kind == "rotate":
                turn = min(p["angular_speed"] * dt, max(abs(p["angle"]) - covered, 0.0))
                covered += turn
            for arm in phase.arms:
                tr_n, rot_n = np.zeros(3), np.zeros(3)
                if kind == "approach":
                    tr_n[2] = p["speed"] * dt
                elif kind == "spiral_search":
                    if spiral_radius(t, p["speed"], p["pitch"]) > p["radius"]:
                        raise self._abort(phase, "spiral exhausted", "the spiral reached "
                                          f"its radius {p['radius'] * 1e3:.1f} mm without its "
                                          "guard firing", arm)
                    tr_n = spiral_increment(t, dt, p["speed"], p["pitch"])
                elif kind == "notch_find":
                    rot_n[2] = -CLOCKWISE * p["angular_speed"] * dt
                elif kind == "screw_in":
                    others = any(regrasp[o].mode != "turn" for o in phase.arms if o != arm)
                    tr_n, rot_n = self._screw(phase, arm, states, regrasp[arm], jam[arm],
                                              others)
                elif kind == "move":
                    tr_n = move_step.copy()
                elif kind == "rotate":
                    rot_n[2] = math.copysign(turn, p["angle"])
                nominal[arm] = (tr_n, rot_n, phase.frame if kind == "move" else "tool")
            self._act(phase, index, readings, nominal, regrasp, t)
            cell.step()
            cycle += 1
            self.result.cycles += 1

    def _timed_out(self, phase: Phase, covered: float, length: float) -> str:
        """What was left undone when a phase met the safety time-out (max_phase_time): a
        move or rotate ends itself once its way is covered, and a task's terminate guard may
        end any phase, so neither is "nothing to end it"."""
        p = phase.params
        if phase.kind == "move":
            return (f"before the move covered its {length * 1e3:.4g} mm "
                    f"({covered * 1e3:.4g} mm so far, at {p.get('speed', 0.01) * 1e3:g} mm/s)")
        if phase.kind == "rotate":
            return (f"before the rotation covered its {math.degrees(abs(p['angle'])):.4g} deg "
                    f"({math.degrees(covered):.4g} deg so far, at "
                    f"{math.degrees(p['angular_speed']):g} deg/s)")
        if phase.guards or self.task.terminate:
            return "without a guard firing"
        return "with nothing to end it (no 'for' and no guard)"

    def _wrist_limit(self, phase: Phase, states: dict[str, ArmState],
                     wrist: dict[str, tuple[float, float]]) -> None:
        """Abort a turning phase whose arm has run into the wrist limit it turns towards (it
        would only stall there until its time-out)."""
        for arm, (last, direction) in wrist.items():
            st = states[arm]
            step = st.wrist_angle - last
            if abs(step) > 1e-6:  # rad per cycle: turning (even slowly), not stalled
                direction = math.copysign(1.0, step)
            wrist[arm] = (st.wrist_angle, direction)
            if near_wrist_limit(st.wrist_angle, direction, st.wrist_limits, math.radians(1.0)):
                raise self._abort(
                    phase, "wrist limit",
                    f"{arm} reached its wrist limit at "
                    f"{math.degrees(st.wrist_angle):.0f} deg after turning "
                    f"{math.degrees(abs(self.track[arm].rotation)):.0f} deg without its guard "
                    "firing", arm)

    def _screw(self, phase: Phase, arm: str, states: dict[str, ArmState], rg: _Regrasp,
               jam: tuple[deque[float], deque[float]],
               others_regrasping: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Nominal motion of a screwing arm this cycle, running its re-grasp state machine:
        turn -> open (lifting off) -> back -> lower -> close -> turn. `states`: every arm's,
        read this cycle. While another arm of the phase re-grasps, a turning arm holds still:
        the parts are never both let go of, and a part let go of must not be turned by the
        other (a released bolt would turn with its nut)."""
        st = states[arm]
        p, dt, cell = phase.params, self.dt, self.cell
        w = p["angular_speed"]
        rot, lift = np.zeros(3), np.zeros(3)
        rg.cycles += 1
        settle = max(1, round(self.options.gripper_time / dt))
        rg.quiet = max(0, rg.quiet - 1)
        if rg.mode == "turn" and others_regrasping:
            self.track[arm].turn_wrist = st.wrist_angle
            if rg.advance is not None:  # the other hand, its frame, re-grasps the part
                rg.advance.release()
            return lift, rot
        if rg.mode == "turn":
            margin = p.get("regrasp_margin", math.radians(5.0))
            commanded, achieved = jam
            if len(commanded) == commanded.maxlen and stalled(commanded, achieved,
                                                              self.options.jam_ratio):
                raise self._abort(phase, "jam", f"jam, {arm} turned "
                                  f"{abs(sum(achieved)):.3f} rad of {abs(sum(commanded)):.3f} "
                                  f"rad commanded in {self.options.jam_window:.1f} s", arm)
            tr = self.track[arm]
            velocity = 0.0 if tr.turn_wrist is None else st.wrist_angle - tr.turn_wrist
            if near_wrist_limit(st.wrist_angle, velocity, st.wrist_limits, margin):
                if rg.advance is not None:  # never let go of a bolt that is not in its thread
                    self._advance_short(phase, arm, rg.advance.before_release(), p["pitch"])
                lo, hi = st.wrist_limits
                # turn back to two margins from the other limit (or by `regrasp_back`)
                target = lo + 2.0 * margin if velocity > 0 else hi - 2.0 * margin
                # away from the limit it reached (clockwise turns the wrist towards +)
                rg.back_dir = -CLOCKWISE if velocity > 0 else CLOCKWISE
                if (target - st.wrist_angle) * rg.back_dir <= 0.0:
                    # the margins overlap: turning back would reach the other limit's margin,
                    # and the hand would re-grasp again at once, for ever (the guards, paused
                    # while it re-grasps, never saw a cycle)
                    raise self._abort(
                        phase, "no room to re-grasp",
                        f"{arm} cannot re-grasp: a regrasp margin of "
                        f"{math.degrees(margin):.3g} deg leaves no room to turn back within "
                        f"its wrist's {math.degrees(lo):.0f} to {math.degrees(hi):.0f} deg "
                        f"(the margin must be under a third of that range, "
                        f"{math.degrees(hi - lo) / 3.0:.0f} deg)", arm)
                rg.mode, rg.cycles = "open", 0
                rg.back_left = min(p.get("regrasp_back", math.inf), abs(st.wrist_angle - target))
                tr.turn_wrist = None
                rg.released_at = np.array(st.tool_position, dtype=float)
                rg.released_on = point_on_counterpart(arm, states)
                if rg.advance is not None:
                    rg.advance.release()
                cell.open_gripper(arm)
                self.track[arm].expect_holding = False
                self._event("regrasp", f"{arm} opens at wrist {math.degrees(st.wrist_angle):.0f}"
                            " deg to re-grasp", arm)
                return lift, rot
            rot[2] = CLOCKWISE * w * dt
            if tr.turn_wrist is not None:
                commanded.append(rot[2])
                achieved.append(velocity)
            tr.turn_wrist = st.wrist_angle
            if "pitch" in p:
                self._check_advance(phase, arm, states, rg, velocity, p["pitch"])
            return lift, rot
        # Released, the compliant hand springs forward by its push; lifting it off keeps the
        # open fingers clear of the block while they turn back.
        step_lift = self.options.regrasp_lift / settle
        if rg.mode == "open":
            lift[2] = -step_lift
            if rg.cycles >= settle:
                rg.mode, rg.cycles = "back", 0
            return lift, rot
        if rg.mode == "back":
            # three times the screwing speed, but never over the cell's monitored turn speed:
            # `screw_in ... speed 130 deg/s` would otherwise trip the speed limit (390 deg/s)
            # in its first re-grasp, a motion the skill never wrote
            speed = min(p.get("back_speed", 3.0 * w), self.cell.safety.max_tool_turn_speed)
            step = min(speed * dt, rg.back_left)
            rg.back_left -= step
            rot[2] = rg.back_dir * step
            if rg.back_left <= 1e-12:
                rg.mode, rg.cycles = "lower", 0
            return lift, rot
        if rg.mode == "lower":
            # back to where the hand let go on the part, which stays put in its thread but
            # moves with the other part's compliant hand (unloaded, it springs back by the
            # push: 3 mm in `screw`), so the jaws close on the same place of the part every time
            assert rg.released_at is not None
            target = regrasp_target(rg.released_at, rg.released_on, states)
            togo = st.tool_rotation.T @ (target - st.tool_position)  # tool frame
            dist = float(np.linalg.norm(togo))
            # proportional approach: the lagging arm must not overshoot onto the part
            lift = togo * min(0.3, step_lift / dist) if dist > 0.0 else lift
            if dist < 1e-4 or rg.cycles >= 6 * settle:
                rg.mode, rg.cycles = "close", 0
                cell.close_gripper(arm)
            return lift, rot
        # close: wait for the fingers, then expect the part again and carry on turning
        if rg.cycles >= settle:
            if not st.holding:
                raise self._abort(phase, "re-grasp failed",
                                  f"{arm} did not re-grasp the part", arm)
            rg.mode, rg.cycles, rg.quiet = "turn", 0, settle
            rg.count += 1
            self.result.regrasps += 1
            self.track[arm].expect_holding = True
            jam[0].clear()
            jam[1].clear()
            self._begin_laws(phase)  # inputs before the re-grasp must not teach the vertices
            self._event("regrasp", f"{arm} re-grasped (regrasp {self.result.regrasps})", arm)
        return lift, rot

    def _check_advance(self, phase: Phase, arm: str, states: dict[str, ArmState],
                       rg: _Regrasp, turn: float, pitch: float) -> None:
        """Every half turn of the holding hand, and before it lets go, its advance against the
        pitch (AdvanceCheck): a re-grasp segment is under one turn, and a bolt that is not in
        its thread falls when the hand lets go of it."""
        if rg.advance is None:
            rg.advance = AdvanceCheck(pitch, self.options.advance_ratio)
        st = states[arm]
        position = np.asarray(st.tool_position, dtype=float)
        approach = np.asarray(st.tool_rotation, dtype=float)[:, 2]  # tool z, into the part
        partner = counterpart_hand(arm, states)
        if partner is not None:
            # the advance into the part the other hand holds, in that hand's tool frame: the
            # compliant hand and its part may move and tilt to meet the bolt
            position = in_tool_frame(partner, position)
            approach = np.asarray(partner.tool_rotation, dtype=float).T @ approach
        short = rg.advance.update(position, approach, turn)
        self._advance_short(phase, arm, short, pitch)


    def _advance_short(self, phase: Phase, arm: str, short: tuple[float, float, float] | None,
                       pitch: float) -> None:
        """Abort on an AdvanceCheck verdict that fell short."""
        if short is not None:
            turned, advanced, want = short
            got, needed = shortfall_mm(advanced, want)
            raise self._abort(
                phase, "not advancing",
                f"not advancing, {arm} turned "
                f"{math.degrees(turned):.0f} deg and advanced {got} mm "
                f"(a thread of pitch {pitch * 1e3:g} mm needs at least {needed} mm): "
                "the part does not follow its thread (not in it, jammed or slipping)", arm)

    def _act(self, phase: Phase, index: int, readings: dict[str, ArmReading],
             nominal: dict[str, tuple[np.ndarray, np.ndarray, str]],
             regrasp: dict[str, _Regrasp], t: float) -> None:
        """Evaluate controllers, command, learn, record and keep the statistics."""
        cell = self.cell
        corr_t = {a: np.zeros(3) for a in cell.arms}
        corr_r = {a: np.zeros(3) for a in cell.arms}
        outputs: dict[str, dict[str, float]] = {a: {} for a in cell.arms}
        active = set(phase.controllers)
        # while one hand of a screw_in re-grasps, the force path through the parts is open for
        # every hand of the phase: their controllers pause, as the re-grasping hand's do
        regrasping = any(r.mode != "turn" for r in regrasp.values())
        for name, law in self.laws.items():
            spec = law.spec
            arm = spec.output.arm
            free = arm not in regrasp or not regrasping
            if name in active and free and arm in readings:
                r = readings[arm]
                x = np.array([read_signal(i.signal, readings, t) for i in spec.inputs])
                error, drift = output_error(spec, r)
                u = law.correction(x, error)
                if not math.isfinite(u):
                    raise self._abort(phase, f"controller {name} non-finite",
                                      f"non-finite output of controller {name}")
                if spec.output.motion == "rotate":
                    corr_r[arm][2] += u
                    self.track[arm].drift_rotation += u
                else:
                    corr_t[arm][AXIS[spec.output.axis]] += u
                    self.track[arm].drift[AXIS[spec.output.axis]] += u
                # free flight (approach): controllers act but don't learn (NON_LEARNING_PHASES)
                if name in self.learning and phase.kind not in NON_LEARNING_PHASES:
                    law.learn(x, error, drift)
                    self.input_sums[name] = self.input_sums.get(name, 0.0) + x
                    self.input_counts[name] = self.input_counts.get(name, 0) + 1
                outputs[arm][name] = u  # recorded only where active: 0 would read as "stay"
        for arm in cell.arms:
            over = self._over_speed(arm, nominal.get(arm), corr_t[arm], corr_r[arm],
                                    outputs[arm])
            if over is not None:
                raise self._abort(phase, over.split(":")[0], over, arm)
        for arm in cell.arms:
            if arm in nominal:
                tr_n, rot_n, frame = nominal[arm]
                if frame != "tool":
                    cell.command(arm, tr_n, rot_n, frame=frame)
                    tr_n, rot_n = np.zeros(3), np.zeros(3)
                cell.command(arm, tr_n + corr_t[arm], rot_n + corr_r[arm], frame="tool")
            elif corr_t[arm].any() or corr_r[arm].any():
                cell.command(arm, corr_t[arm], corr_r[arm], frame="tool")
        # statistics of the force error (the summary's RMS and peaks), over the force-controlled
        # cycles: while a screwing hand re-grasps, its fingers are open and no desired force
        # can apply, so those cycles would only count the missing push (the recording has them);
        # an arm the phase does not name has no desired force either (the nut-hand holding the
        # nut that the bolt-hand alone pushes on read as 3-4 N of error)
        head = self.result.arms
        pstats = self.result.phases.setdefault(phase.name, ForceStats())
        for arm, r in readings.items():
            if arm not in phase.arms:
                continue
            if arm in regrasp and regrasping:
                self.result.regrasp_cycles += 1
                continue
            e = r.error
            self.result.force[arm].add(e)
            if arm in head:
                pstats.add(e)
        if self.recorder is not None:
            frames = {
                arm: ArmFrame(
                    wrench=np.array(r.state.wrench, dtype=float),
                    desired=r.desired,
                    error=r.error,
                    tool_position=np.array(r.state.tool_position, dtype=float),
                    wrist_angle=float(r.state.wrist_angle),
                    outputs=outputs[arm],
                )
                for arm, r in readings.items()
            }
            poses: dict[str, BodyPose] = cell.body_poses()
            self.recorder.log_cycle(CycleFrame(
                time=cell.time(), practice=self.planned.index, phase_index=index,
                phase=phase.name, arms=frames, poses=poses))
        if self.on_progress is not None and self.result.cycles % self.options.progress_every == 0:
            # per axis: a norm over all three hid a working z loop under an uncontrolled x
            arms = [a for a in head if a in readings]
            sq = sum((readings[a].error[:3] ** 2 for a in arms), np.zeros(3)) / max(len(arms), 1)
            err = (float(np.sqrt(sq[0])), float(np.sqrt(sq[1])), float(np.sqrt(sq[2])))
            self.on_progress(Progress(self.planned.index, self.planned.stage, phase.name,
                                      cell.time(), err))

    def _guard_fired(self, phase: Phase, guard: Guard, terminal: bool) -> bool:
        label = guard.label or ("terminate" if terminal else f"{phase.name}_done")
        where = describe_phase(phase)
        # the arm whose signals it reads, if they are one arm's (a time-out reads none)
        arms = {p.signal.arm for p in guard.parts() if p.signal is not None and p.signal.arm}
        arm = arms.pop() if len(arms) == 1 else None
        if guard.outcome == "fail":
            self._event(label, f"{where}: fail guard {describe_guard(guard)}", arm)
            raise self._abort(phase, label,
                              f"fail guard {label!r} fired ({describe_guard(guard)})", arm)
        self._event(label, f"{where}: {describe_guard(guard)}", arm)
        return terminal

    def surface_inputs(self, name: str, law: FuzzyLaw) -> np.ndarray:
        """Mean inputs the controller saw in this step (the fixed values of its surface)."""
        if name in self.input_sums:
            return self.input_sums[name] / self.input_counts[name]
        return np.array([0.5 * (p.lo + p.hi) for p in law.controller.partitions])


def shortfall_mm(advanced: float, want: float) -> tuple[str, str]:
    """An advance (m) that fell short of `want` (m) and `want`, in mm with the fewest decimals
    (2 to 6) that tell them apart: at 2 alone, 0.698 mm read as "advanced 0.70 mm ... needs at
    least 0.70 mm"."""
    for digits in range(2, 7):
        got, needed = f"{advanced * 1e3:.{digits}f}", f"{want * 1e3:.{digits}f}"
        if got != needed:
            break
    return got, needed


def over_limit(value: float, limit: float, digits: int) -> tuple[str, str]:
    """A value over its limit and the limit, with `digits` decimals or as many more (up to 6)
    as tell them apart: at one, 60.04 N read as "|F| = 60.0 N > 60.0 N"."""
    for d in range(digits, 7):
        got, bound = f"{value:.{d}f}", f"{limit:.{d}f}"
        if got != bound:
            break
    return got, bound


def carried_check(check: AdvanceCheck | None, pitch: float | None) -> AdvanceCheck | None:
    """The thread check a screw_in takes over from the screw_in before it: the same one when
    it checks the same pitch, else none (a new one starts with the phase's first reading)."""
    return check if check is not None and pitch is not None and check.pitch == pitch else None


def point_on_counterpart(arm: str, states: dict[str, ArmState]
                         ) -> tuple[str, np.ndarray] | None:
    """`arm`'s tool position in the tool frame of the other hand that holds a part (its name
    with it), or None when no other hand holds one."""
    other = counterpart_name(arm, states)
    if other is None:
        return None
    return other, in_tool_frame(states[other], states[arm].tool_position)


def in_tool_frame(hand: ArmState, point: np.ndarray) -> np.ndarray:
    """A base-frame point in `hand`'s tool frame."""
    offset = np.asarray(point, dtype=float) - np.asarray(hand.tool_position, dtype=float)
    return np.asarray(hand.tool_rotation, dtype=float).T @ offset


def regrasp_target(released_at: np.ndarray, released_on: tuple[str, np.ndarray] | None,
                   states: dict[str, ArmState]) -> np.ndarray:
    """The base-frame point a re-grasping hand returns to: where it let go, moved with the hand
    that held the other part then, if that hand still holds it."""
    if released_on is not None:
        st = states.get(released_on[0])
        if st is not None and st.holding:
            return np.asarray(st.tool_position, dtype=float) + st.tool_rotation @ released_on[1]
    return released_at


def counterpart_name(arm: str, states: dict[str, ArmState]) -> str | None:
    """Another hand that holds a part (the block a bolt is screwed into), if any: the first in
    the cell's order."""
    return next((other for other, st in states.items() if other != arm and st.holding), None)


def counterpart_hand(arm: str, states: dict[str, ArmState]) -> ArmState | None:
    """The state of `counterpart_name`'s hand, if any."""
    other = counterpart_name(arm, states)
    return None if other is None else states[other]


def describe_guard(g: Guard) -> str:
    """A guard as the skill writes it, e.g. `impulse |torque(bolt_hand, z)| > 0.3 N*m within
    0.1 s`, `and` parts joined by ` and `; a time-out as `time-out 10 s`."""
    return " and ".join(_describe_condition(part) for part in g.parts())


# Each signal's unit as the language writes it (docs/language.md): lengths and angles are SI
# (m, rad) in the Program, so a guard's text shows them as written,
# `|rotation(bolt_hand)| > 400 deg`, not 6.98132; forces and torques keep their unit too.
_SHOWN_IN = {"travel": (1e3, "mm"), "drift": (1e3, "mm"), "distance": (1e3, "mm"),
             "rotation": (180.0 / math.pi, "deg"), "wrist_angle": (180.0 / math.pi, "deg"),
             "force": (1.0, "N"), "force_error": (1.0, "N"),
             "torque": (1.0, "N*m"), "torque_error": (1.0, "N*m")}


def _describe_condition(g: Guard) -> str:
    if g.kind == "timeout":
        return f"time-out {g.value:g} s"
    sig = g.signal.written() if g.signal is not None else "?"
    scale, unit = _SHOWN_IN.get(g.signal.kind, (1.0, "")) if g.signal is not None else (1.0, "")
    value = f"{g.value * scale:.6g}{' ' + unit if unit else ''}"
    op = g.op
    if op.startswith("abs"):  # `|force(bolt_hand, x)| > 2 N`, as it is written
        sig, op = f"|{sig}|", op[3:]
    if g.kind in ("impulse", "mean"):
        return f"{g.kind} {sig} {op} {value} within {g.window:g} s"
    held = f" for {g.window:g} s" if g.window > 0.0 else ""
    return f"{sig} {op} {value}{held}"


def run_program(
    program: Program,
    cell: Cell,
    scenario: Scenario,
    options: RunOptions,
    laws: dict[str, ControlLaw],
    recorder: RecorderLike | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    controller_kind: str = "fuzzy",
) -> RunResult:
    """Run the practice plan; stop at the first step that fails (its cause names the phase).

    `laws` are updated in place (learning); `RunResult.completed_vertices` holds the vertices
    after the last step that completed, and `completed_steps` the plan up to it (the history's
    steps first), which is what `--save` writes. Ctrl-C inside a step ends it like an abort and
    then raises RunInterrupted carrying the run so far."""
    result = RunResult(program.name, scenario.name, options.seed, controller_kind)
    result.resumed_after = len(options.history)
    started = wallclock.perf_counter()
    scene_logged = False
    # each with its MSE per arm.axis; a loaded run's history first, so that the plan (and an
    # `until settled` stage) and the rate schedules go on from it
    done: list[tuple[PlannedStep, Mapping[str, float]]] = list(options.history)
    result.completed_steps = list(done)
    goal = practice_goal(program, options.practice, done)
    while (planned := next_step(program, goal, done)) is not None:
        task = program.tasks.get(planned.task)
        if task is None:
            raise ValueError(f"practice step {planned.index} names no task {planned.task!r}")
        ran = [p for p, _ in done]
        exp = {n: experience(ran, planned.index, n) for n in program.controllers}
        step = PracticeStep(program, task, planned, cell, laws, options, recorder, on_progress)
        res = step.run(scenario, options.seed, exp)
        if recorder is not None and not scene_logged:
            recorder.log_scene(cell.visual_shapes())
            scene_logged = True
        result.physics_steps += cell.physics_steps()
        result.practice.append(res)
        mse = {f"{arm}.{axis}": v for arm, stats in res.counted().items()
               for axis, v in stats.mse().items()}
        if recorder is not None:
            surfaces = _surfaces(step, laws, planned)
            recorder.end_practice(planned.index, res.to_dict(), mse, surfaces)
        if not res.success:
            break
        result.completed_vertices = learned_vertices(laws)
        done.append((planned, mse))
        result.completed_steps = list(done)
        note = settle_note(program, done)
        if note is not None:
            result.notes.append(note)
    result.wall_time_s = wallclock.perf_counter() - started
    if result.interrupted:
        raise RunInterrupted(result)
    return result


def settle_note(program: Program, done: list[tuple[PlannedStep, Mapping[str, float]]]
                ) -> str | None:
    """What to tell the user when the last step settled its stage before its repeat count."""
    last = done[-1][0]
    if not last.settle:
        return None
    stage = program.curriculum[last.stage_index]
    errors = [learning_error(program, stage.learn, m) for p, m in done
              if p.stage_index == last.stage_index]
    if not settled(errors) or len(errors) >= stage.repeat:
        return None
    return (f"stage {stage.name} settled after {len(errors)} of {stage.repeat} steps: the "
            f"mean-squared force error its controllers correct went {errors[-2]:.3g} -> "
            f"{errors[-1]:.3g} N^2, less than {SETTLED_FALL:.0%} lower")


def _surfaces(step: PracticeStep, laws: dict[str, ControlLaw],
              planned: PlannedStep) -> list[Surface]:
    """The control surface (or curve, for one input) of every fuzzy controller after the step;
    those that learned in it first."""
    names = [n for n in planned.learn if n in laws]
    names += [n for n in laws if n not in names]
    return [control_surface(law, step.surface_inputs(name, law))
            for name in names if isinstance(law := laws[name], FuzzyLaw)]
