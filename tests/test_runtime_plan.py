"""Unit tests of the practice plan, the control laws and the summary's JSON shape."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skilllang.compile.program import (
    ControllerSpec,
    InputVar,
    OutputVar,
    Phase,
    Program,
    SignalRef,
    SourceSpan,
    Stage,
    Task,
)
from skilllang.fuzzy import Controller, LearningRule, Partition
from skilllang.runtime import (
    ForceStats,
    PidGains,
    PidLaw,
    PracticeResult,
    RunResult,
    fuzzy_laws,
    practice_plan,
    summary_table,
)
from skilllang.runtime.plan import experience, learning_error, next_step, settled
from skilllang.runtime.summary import side_by_side

SPAN = SourceSpan("t.skill", 1, 1)


def spec(name: str, axis: str, learning: LearningRule | None) -> ControllerSpec:
    part = Partition.uniform(-10.0, 10.0, 5)
    inp = InputVar("Err", SignalRef("force_error", "bolt_hand", axis), ("A", "B", "C", "D", "E"),
                   "N")
    out = OutputVar(f"Move{axis}", "bolt_hand", "translate", axis, {}, "mm")
    return ControllerSpec(name, (inp,), out, Controller.zeros(name, [part]), frozenset(),
                          learning, SPAN)


def program(curriculum: tuple[Stage, ...] = ()) -> Program:
    rule = LearningRule(kind="a", rate=1e-5, halve_every=2, rate_min=1e-6)
    hold = Phase("hold", "hold", ("bolt_hand",), ("Z",), {("bolt_hand", "z"): -3.0}, {},
                 {"duration": 1.0}, ())
    tasks = {"main": Task("main", (hold,), ()), "z_only": Task("z_only", (hold,), ())}
    ctrls = {"Z": spec("Z", "z", rule), "X": spec("X", "x", rule), "F": spec("F", "y", None)}
    return Program("p", "t.skill", "0" * 64, ctrls, tasks, "main", curriculum)


def test_plan_without_curriculum_runs_the_main_task() -> None:
    plan = practice_plan(program(), None)
    assert [(s.index, s.stage, s.task) for s in plan] == [(0, "main", "main")]
    assert plan[0].learn == ("Z", "X")  # only controllers with a learning clause
    assert len(practice_plan(program(), 3)) == 3


def test_plan_runs_the_curriculum_first_then_the_main_task() -> None:
    cur = (Stage("z", "z_only", ("Z",), repeat=2), Stage("x", "z_only", ("X",)))
    plan = practice_plan(program(cur), None)
    assert [(s.stage, s.learn) for s in plan] == [
        ("z", ("Z",)), ("z", ("Z",)), ("x", ("X",)), ("main", ("Z", "X"))]
    assert [s.stage for s in practice_plan(program(cur), 2)] == ["z", "z"]
    longer = practice_plan(program(cur), 6)
    assert [s.stage for s in longer] == ["z", "z", "x", "main", "main", "main"]
    # the rate schedule counts each controller's own practice
    assert [experience(longer, i, "X") for i in range(6)] == [0, 0, 0, 1, 2, 3]
    assert [experience(longer, i, "Z") for i in range(6)] == [0, 1, 2, 2, 3, 4]


def walk(prog: Program, practice: int | None, errors: list[float]) -> list[str]:
    """The stages next_step runs when the steps' error along bolt_hand z (what Z corrects)
    goes as `errors` (one per step, the last repeated), x and y being noise to ignore."""
    done: list = []
    while (step := next_step(prog, practice, done)) is not None:
        e = errors[min(len(done), len(errors) - 1)]
        done.append((step, {"bolt_hand.z": e, "bolt_hand.x": 100.0 * (len(done) % 2),
                            "bolt_hand.y": 7.0}))
        assert len(done) < 50
    return [s.stage for s, _ in done]


def test_a_stage_until_settled_ends_when_its_error_stops_falling() -> None:
    cur = (Stage("z", "z_only", ("Z",), repeat=6, settle=True), Stage("x", "z_only", ("X",)))
    # falls 50%, then 2% (< 5%): settled after the third step
    assert walk(program(cur), None, [1.0, 0.5, 0.49]) == ["z", "z", "z", "x", "main"]
    # falls 10% every step: all six
    assert walk(program(cur), None, [0.9 ** k for k in range(10)]) == ["z"] * 6 + ["x", "main"]
    # rises: settled after two
    assert walk(program(cur), None, [1.0, 1.2]) == ["z", "z", "x", "main"]
    # --practice N: N steps still, the main task repeating after the curriculum
    assert walk(program(cur), 7, [1.0, 0.5, 0.49]) == ["z", "z", "z", "x", "main", "main",
                                                       "main"]
    assert walk(program(cur), 2, [1.0, 0.99]) == ["z", "z"]
    # without `until settled` the error does not matter
    plain = (Stage("z", "z_only", ("Z",), repeat=3),)
    assert walk(program(plain), None, [1.0, 1.0]) == ["z", "z", "z", "main"]
    # the longest plan (the progress total) is the one that never settles
    assert [s.stage for s in practice_plan(program(cur), None)] == ["z"] * 6 + ["x", "main"]


def test_the_settling_error_is_along_what_the_stage_learns() -> None:
    prog = program()
    mse = {"bolt_hand.x": 1.0, "bolt_hand.y": 2.0, "bolt_hand.z": 4.0}
    assert learning_error(prog, ("Z",), mse) == 4.0
    assert learning_error(prog, ("Z", "X"), mse) == 5.0
    assert learning_error(prog, (), mse) == 7.0  # nothing translates: all of it
    assert settled([1.0, 0.96]) and not settled([1.0, 0.94]) and not settled([1.0])


def test_plan_rejects_zero_steps() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        practice_plan(program(), 0)


def test_fuzzy_laws_learn_on_a_copy_of_the_program() -> None:
    prog = program()
    laws = fuzzy_laws(prog)
    z = laws["Z"]
    z.begin_practice(0)
    for _ in range(20):
        x = np.array([4.0])
        z.correction(x, 4.0)
        z.learn(x, 4.0, 0.0)
    assert z.correction(np.array([4.0]), 4.0) > 0.0  # sign +1: a positive error -> positive move
    assert not prog.controllers["Z"].controller.vertices.any()  # the program is untouched
    # a controller without a learning clause never changes
    f = laws["F"]
    f.correction(np.array([3.0]), 3.0)
    f.learn(np.array([3.0]), 3.0, 0.0)
    assert not f.controller.vertices.any()


def test_pid_law_sign_and_reset() -> None:
    law = PidLaw(spec("Z", "z", None), PidGains(kp=1e-4, ki=1e-5, kd=0.0))
    u1 = law.correction(np.zeros(1), 2.0)
    u2 = law.correction(np.zeros(1), 2.0)
    assert u1 > 0.0 and u2 > u1  # proportional plus a growing integral
    law.reset_state()
    assert law.correction(np.zeros(1), 2.0) == pytest.approx(u1)
    assert PidLaw(spec("Z", "z", None), PidGains(1e-4)).correction(np.zeros(1), -2.0) < 0.0


def test_force_stats() -> None:
    s = ForceStats()
    s.add(np.array([1.0, -2.0, 0.0, 9.0, 9.0, 9.0]))
    s.add(np.array([-1.0, 0.0, 4.0, 9.0, 9.0, 9.0]))
    assert s.mse() == {"x": 1.0, "y": 2.0, "z": 8.0}
    assert s.peaks() == {"x": 1.0, "y": 2.0, "z": 4.0}
    assert s.mean() == {"x": 0.0, "y": -1.0, "z": 2.0}
    both = s.merge(s)
    assert both.n == 4 and both.mse() == s.mse()


def test_summary_json_shape() -> None:
    p = PracticeResult(0, "main", "screw", success=True, regrasps=2, sim_time_s=12.5,
                       arms=("bolt_hand",))
    p.force = {"bolt_hand": ForceStats(), "nut_hand": ForceStats()}
    p.force["bolt_hand"].add(np.array([0.5, -0.5, 1.0, 0, 0, 0]))
    p.force["nut_hand"].add(np.array([9.0, 9.0, 9.0, 0, 0, 0]))  # not a headline arm
    run = RunResult("screw", "default", 0, "fuzzy", [p], recording="runs/x.rrd")
    doc = json.loads(json.dumps(run.to_dict()))
    assert doc["success"] is True and doc["recording"] == "runs/x.rrd"
    step = doc["practice"][0]
    for key in ("success", "regrasps", "sim_time_s", "rms_force_error_n", "peak_force_error_n"):
        assert key in step
    assert set(step["rms_force_error_n"]) == {"x", "y", "z"}
    assert step["peak_force_error_n"]["z"] == 1.0
    assert step["rms_force_error_n"]["x"] == 0.5
    assert step["regrasps"] == 2
    failed = PracticeResult(1, "main", "screw", success=False, cause="phase 'screw_in': jam")
    run.practice.append(failed)
    assert run.to_dict()["success"] is False
    assert "jam" in summary_table(run)


def test_side_by_side_keeps_both_blocks() -> None:
    text = side_by_side("a\nbb\nccc", "1\n2")
    assert text.splitlines() == ["a      1", "bb     2", "ccc"]


def test_side_by_side_stacks_the_blocks_when_the_terminal_is_too_narrow() -> None:
    left, right = "a" * 50 + "\nb", "c" * 50 + "\nd"
    assert side_by_side(left, right, columns=104).splitlines()[0] == "a" * 50 + "    " + "c" * 50
    assert side_by_side(left, right, columns=103) == left + "\n\n" + right
