"""A run that goes wrong on the real cell: a wrench over the safety limits, a lost part and a
non-finite reading each stop the arms, name the phase and the cause, exit 1, and still leave a
complete recording (and the vertices of the practice steps that completed)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from test_run_cli import TINY  # the tiny learning skill of the CLI tests
from test_sequences import line_of

from skilllang.cli import main, run_commands
from skilllang.cli.run_commands import new_cell
from skilllang.compile import compile_file
from skilllang.fuzzy import load_vertices
from skilllang.record import load_recording

pytestmark = pytest.mark.slow  # end-to-end runs on the real cell: -m 'not slow' skips them

# No force control: the bolt-hand reaches the block face, then is driven 40 mm further into it.
PUSH = """skill push
task t
    approach bolt_hand speed 5 mm/s
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s as no_contact
    move bolt_hand by z 40 mm speed 20 mm/s
main t
"""

# A short force-controlled hold that learns: two practice steps of it take a few seconds.
HOLD = TINY.replace("hold bolt_hand for 0.2 s", "hold bolt_hand for 0.4 s")
assert HOLD != TINY


# The bolt lands on the block face 8 mm beside the hole and is screwed there: it cannot advance.
FACE = HOLD.replace("""    learn rule a rate 0.01 mm/N
task t
    hold bolt_hand for 0.4 s force z = -1 N using ZCtl
""", """task t
    move bolt_hand by x 8 mm speed 10 mm/s
    approach bolt_hand speed 5 mm/s
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s as no_contact
    rotate bolt_hand by -150 deg speed 60 deg/s force z = -3 N using ZCtl
    screw_in bolt_hand speed 60 deg/s pitch 3 mm force z = -3 N using ZCtl
        regrasp margin 5 deg back 280 deg
        fail after 20 s as too_slow
""")


def scenario(tmp_path: Path, name: str, **params: float) -> Path:
    path = tmp_path / f"{name}.toml"
    lines = [f'name = "{name}"', 'task = "screw"', "", "[params]"]
    lines += [f"{k} = {float(v)!r}" for k, v in params.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def stopping_cell(stops: list[float]):
    """The real cell, noting the simulated time of every `stop()` the interpreter calls."""

    def make(gui: bool = False):
        cell = new_cell(gui)

        def stop() -> None:
            stops.append(cell.time())
            type(cell).stop(cell)

        cell.stop = stop
        return cell

    return make


def written_at(skill: Path, text: str, subtask: str) -> str:
    """`path:line:col` of the subtask line of `text` that starts with `subtask`."""
    return f"{skill}:{line_of(text, '    ' + subtask + ' ')}:5"


def run_json(argv: list[str], capsys) -> tuple[int, dict, str]:
    code = main([*argv, "--json"])
    out, err = capsys.readouterr()
    return code, json.loads(out), err


def assert_complete_recording(rrd: Path, doc: dict) -> None:
    """The aborted step is in the file as it happened: its cycles, the abort event, its
    summary, and the run's summary."""
    rec = load_recording(rrd)
    last = doc["practice"][-1]
    fz = rec.scalars("arms/bolt_hand/force/z").in_practice(last["index"])
    assert len(fz) == last["cycles"] > 0
    aborts = [e for e in rec.events() if e.label == "abort"]
    assert [e.practice for e in aborts] == [last["index"]]
    assert rec.practice_summaries()[last["index"]]["cause"] == last["cause"]
    summary = rec.summary
    assert summary is not None and summary["success"] is False


def test_pushing_into_the_block_stops_at_a_safety_limit(tmp_path, capsys, monkeypatch) -> None:
    # a grip that does not slip first, so the wrench climbs to the cell's limit
    stops: list[float] = []
    monkeypatch.setattr(run_commands, "new_cell", stopping_cell(stops))
    skill, rrd = tmp_path / "push.skill", tmp_path / "push.rrd"
    skill.write_text(PUSH)
    firm = scenario(tmp_path, "firm", grip_force_n=400.0)
    code, doc, err = run_json(["run", str(skill), "--scenario", str(firm), "--record", str(rrd)],
                              capsys)
    assert code == 1
    assert "Traceback" not in err
    cause = doc["practice"][0]["cause"]
    move = f"phase 'move' (move at {written_at(skill, PUSH, 'move')})"
    assert re.match(re.escape(move) + r": (force|torque) limit: (bolt|nut)_hand ", cause), cause
    assert cause in err
    assert len(stops) == 1 and stops[0] == pytest.approx(doc["practice"][0]["sim_time_s"])
    assert_complete_recording(rrd, doc)


def test_a_slipping_grasp_stops_as_a_lost_part(tmp_path, capsys, monkeypatch) -> None:
    stops: list[float] = []
    monkeypatch.setattr(run_commands, "new_cell", stopping_cell(stops))
    skill, rrd = tmp_path / "push.skill", tmp_path / "slip.rrd"
    skill.write_text(PUSH)
    slip = scenario(tmp_path, "slip", grip_force_n=2.0)
    code, doc, err = run_json(["run", str(skill), "--scenario", str(slip), "--record", str(rrd)],
                              capsys)
    assert code == 1
    cause = doc["practice"][0]["cause"]
    head = (f"phase 'move' (move at {written_at(skill, PUSH, 'move')}): lost part: "
            "bolt_hand no longer holds its part (its wrist read up to ")
    assert cause.startswith(head), cause
    # the load it slipped under: a 2 N grip holds about 2 N, so it is a few N, not 0 or 60
    peak = float(cause[len(head):].split(" N ")[0])
    assert 1.0 < peak < 20.0, cause
    assert cause.endswith(" N in the last 0.5 s)"), cause
    assert len(stops) == 1
    assert_complete_recording(rrd, doc)
    # the abort names the arm that lost its part, the contact guard the arm it reads
    events = {e.label: e.arm for e in load_recording(rrd).events()}
    assert events["abort"] == "bolt_hand" and events["contact"] == "bolt_hand"


def test_a_non_finite_reading_stops_the_step_and_keeps_the_completed_ones(
        tmp_path, capsys, monkeypatch) -> None:
    """NaN in the bolt-hand's wrench from the 5th cycle of the second practice step on (the
    real cell stepping; only the reading is spoiled): exit 1, the phase and the signal named,
    the first step's learned vertices saved."""

    def spoiled_cell(gui: bool = False):
        cell = new_cell(gui)
        resets, reads = [], {"n": 0}

        def reset(*args, **kwargs):
            resets.append(1)
            reads["n"] = 0
            return type(cell).reset(cell, *args, **kwargs)

        def state(arm: str):
            st = type(cell).state(cell, arm)
            if arm == "bolt_hand" and len(resets) == 2:
                reads["n"] += 1
                if reads["n"] >= 5:
                    wrench = np.array(st.wrench, dtype=float)
                    wrench[2] = np.nan
                    return dataclasses.replace(st, wrench=wrench)
            return st

        def stop() -> None:
            stops.append(cell.time())
            type(cell).stop(cell)

        cell.reset, cell.state, cell.stop = reset, state, stop
        return cell

    stops: list[float] = []
    monkeypatch.setattr(run_commands, "new_cell", spoiled_cell)
    skill, rrd, vertices = tmp_path / "hold.skill", tmp_path / "nan.rrd", tmp_path / "v.json"
    skill.write_text(HOLD)
    code, doc, err = run_json(["run", str(skill), "--practice", "2", "--record", str(rrd),
                               "--save", str(vertices)], capsys)
    assert code == 1
    assert "Traceback" not in err
    assert [p["success"] for p in doc["practice"]] == [True, False]
    hold = f"phase 'hold' (hold at {written_at(skill, HOLD, 'hold')})"
    assert doc["practice"][1]["cause"] == f"{hold}: non-finite value in the bolt_hand wrench"
    assert len(stops) == 1
    program = compile_file(skill)
    saved = load_vertices(vertices, program.source_hash)
    assert not np.array_equal(saved["ZCtl"], program.controllers["ZCtl"].controller.vertices)
    assert np.all(np.isfinite(saved["ZCtl"]))
    assert_complete_recording(rrd, doc)


def test_a_bolt_turned_on_the_block_face_stops_as_not_advancing(tmp_path, capsys,
                                                               monkeypatch) -> None:
    """With its thread pitch given, screw_in checks every half turn that the held bolt
    advanced at least half a pitch per turn; on the face it does not (the cell's ground
    truth: the thread never engaged), and the run stops before the hand lets go of it."""
    assert "screw_in" in FACE
    stops: list[float] = []
    monkeypatch.setattr(run_commands, "new_cell", stopping_cell(stops))
    skill, rrd = tmp_path / "face.skill", tmp_path / "face.rrd"
    skill.write_text(FACE)
    code, doc, err = run_json(["run", str(skill), "--record", str(rrd)], capsys)
    assert code == 1
    step = doc["practice"][0]
    screw_in = f"phase 'screw_in' (screw_in at {written_at(skill, FACE, 'screw_in')})"
    assert step["cause"].startswith(f"{screw_in}: not advancing, bolt_hand turned 180 deg"), \
        step["cause"]
    assert step["phase_source"] == written_at(skill, FACE, "screw_in")
    assert step["regrasps"] == 0
    assert step["diagnostics"]["thread.state_code"] == 0.0  # free: never in the thread
    assert len(stops) == 1
    assert_complete_recording(rrd, doc)


def test_a_bolt_pushed_hard_on_the_block_face_is_stopped_before_the_hand_lets_go(
        tmp_path, capsys) -> None:
    """Pushed at -5 N the compliant nut-hand and its block give way, so the bolt-hand moves
    down 1.4 mm in the first half turn with no thread (helper-21's case): the advance is taken
    in the nut-hand's tool frame, where the bolt stays on the face."""
    face = FACE.replace("rotate bolt_hand by -150 deg", "rotate bolt_hand by -168 deg").replace(
        "screw_in bolt_hand speed 60 deg/s pitch 3 mm force z = -3 N",
        "screw_in bolt_hand speed 60 deg/s pitch 3 mm force z = -5 N")
    assert face.count("-168 deg") == 1 and face.count("force z = -5 N") == 1
    skill, rrd = tmp_path / "face5.skill", tmp_path / "face5.rrd"
    skill.write_text(face)
    code, doc, _ = run_json(["run", str(skill), "--record", str(rrd)], capsys)
    assert code == 1
    step = doc["practice"][0]
    # seen at the first half turn (in the world frame that one passed, at 1.4 mm)
    assert f"(screw_in at {written_at(skill, face, 'screw_in')}): not advancing, bolt_hand " \
        "turned 180 deg" in step["cause"], step["cause"]
    assert step["regrasps"] == 0  # stopped while the hand still held the bolt
    assert step["diagnostics"]["thread.state_code"] == 0.0
    assert step["diagnostics"]["bolt_hand.holding"] == 1.0


def test_a_turn_past_the_wrist_limit_stops_there_not_at_the_time_out(tmp_path, capsys) -> None:
    """A 400 deg rotate runs into the wrist's limit (its range is about 300 deg, and the turn
    starts inside it) and the phase ends there with the cause, not 60 s later with a
    time-out."""
    skill, rrd = tmp_path / "turn.skill", tmp_path / "turn.rrd"
    skill.write_text("skill turn\ntask t\n    rotate bolt_hand by 400 deg speed 90 deg/s\nmain t\n")
    code, doc, err = run_json(["run", str(skill), "--record", str(rrd)], capsys)
    assert code == 1
    step = doc["practice"][0]
    rotate = re.escape(f"phase 'rotate' (rotate at {skill}:3:5)")
    assert re.fullmatch(rotate + r": bolt_hand reached its wrist limit at "
                        r"-?\d+ deg after turning \d+ deg without its guard firing",
                        step["cause"]), step["cause"]
    turned = int(re.search(r"after turning (\d+) deg", step["cause"]).group(1))
    assert 0 < turned < 360  # up to the limit from where the wrist was, not the 400 deg asked
    # stopped when it got there (90 deg/s), not at the 4.4 s of the whole turn or a time-out
    assert step["sim_time_s"] < min(turned / 90.0 + 1.0, 4.0)
    assert_complete_recording(rrd, doc)


@pytest.mark.parametrize(("phase", "cause"), [
    ("move bolt_hand by z 30 mm speed 1000 mm/s",
     "speed limit: bolt_hand commanded 20 mm in one cycle (1 m/s > 0.25 m/s), by the phase's "
     "own motion 20 mm"),
    ("rotate bolt_hand by 90 deg speed 900 deg/s",
     "speed limit: bolt_hand commanded a turn of 18 deg in one cycle (900 deg/s > 360 deg/s), "
     "by the phase's own motion 18 deg"),
])
def test_a_motion_over_the_monitored_speed_stops_at_its_first_cycle(phase: str,
                                                                     cause: str) -> None:
    """The cell's `max_tool_speed` / `max_tool_turn_speed`: a mistyped speed stops the run
    before the arm moves, naming the phase and what asked for the motion."""
    from skilllang.cell import load_scenario
    from skilllang.compile import compile_source
    from skilllang.runtime import RunOptions, fuzzy_laws, run_program

    program = compile_source(f"skill t\ntask t\n    {phase}\nmain t\n", "t.skill")
    cell = new_cell()
    try:
        cell.reset(load_scenario("default"), 0)
        start = cell.state("bolt_hand")
        res = run_program(program, cell, load_scenario("default"), RunOptions(practice=1),
                          fuzzy_laws(program))
        end = cell.state("bolt_hand")
    finally:
        cell.close()
    step = res.practice[0]
    assert not step.success
    assert step.cause == f"phase '{step.phase}' ({step.phase} at t.skill:3:5): {cause}"
    assert step.sim_time_s <= 0.04
    assert np.linalg.norm(end.tool_position - start.tool_position) < 1e-3  # it never went
    assert abs(end.wrist_angle - start.wrist_angle) < np.radians(1.0)


def test_loaded_vertices_that_command_a_runaway_motion_are_stopped_and_named(
        tmp_path, capsys) -> None:
    """A hand-edited vertex file (0.5 m where the skill learnt 0.1 mm): the first cycle in
    which ZCtl acts stops on the speed limit, naming the controller and its output."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    saved = tmp_path / "v.json"
    assert main(["run", str(skill), "--practice", "1", "--save", str(saved),
                 "--record", str(tmp_path / "a.rrd")]) == 0
    doc = json.loads(saved.read_text())
    doc["controllers"]["ZCtl"]["vertices"] = [0.5] * len(doc["controllers"]["ZCtl"]["vertices"])
    saved.write_text(json.dumps(doc))
    capsys.readouterr()
    code = main(["run", str(skill), "--practice", "1", "--load", str(saved),
                 "--record", str(tmp_path / "b.rrd")])
    err = capsys.readouterr().err
    assert code == 1
    assert ("speed limit: bolt_hand commanded 500 mm in one cycle (25 m/s > 0.25 m/s), by "
            "ZCtl 500 mm") in err, err


@pytest.mark.parametrize("phase", ["hold bolt_hand for 1.5 s", "wait for 1.5 s"])
def test_a_for_longer_than_the_phase_time_out_runs_its_whole_time(phase: str) -> None:
    """`hold ... for 1.5 s` under a 1 s phase time-out: the `for` ends the phase, so the
    safety time-out for phases that nothing ends does not cut it short (it did, with the
    message "with nothing to end it (no 'for' and no guard)")."""
    from skilllang.cell import load_scenario
    from skilllang.compile import compile_source
    from skilllang.runtime import RunOptions, fuzzy_laws, run_program

    program = compile_source(f"skill t\ntask t\n    {phase}\nmain t\n", "t.skill")
    options = RunOptions(practice=1, max_phase_time=1.0)
    cell = new_cell()
    try:
        res = run_program(program, cell, load_scenario("default"), options, fuzzy_laws(program))
    finally:
        cell.close()
    step = res.practice[0]
    assert step.success, step.cause
    assert step.sim_time_s == pytest.approx(1.5, abs=0.05)


@pytest.mark.parametrize(("guard", "ends"), [
    ("fail after 0.5 s and force(bolt_hand, z) > 100 N as never", "without a guard firing"),
    ("fail if force(bolt_hand, z) > 100 N and after 0.5 s as never", "without a guard firing"),
    ("", "with nothing to end it (no 'for' and no guard)"),  # a hold without `for`
])
def test_a_time_out_inside_and_does_not_replace_the_phase_time_out(guard: str, ends: str) -> None:
    """`after 0.5 s and <never>` can never fire: the phase still times out (max_phase_time),
    whichever part the time-out is; a hold with no guard and no `for` times out so too."""
    from skilllang.cell import load_scenario
    from skilllang.compile import compile_source
    from skilllang.runtime import RunOptions, fuzzy_laws, run_program
    from skilllang.runtime.interpreter import RunInterrupted

    text = f"skill t\ntask t\n    hold bolt_hand\n        {guard}\nmain t\n"
    program = compile_source(text, "t.skill")
    polls = iter(range(500))  # a regression would run on: stop it after 500 cycles (10 s)
    options = RunOptions(practice=1, max_phase_time=1.0,
                         stop_requested=lambda: next(polls, None) is None)
    cell = new_cell()
    try:
        res = run_program(program, cell, load_scenario("default"), options, fuzzy_laws(program))
    except RunInterrupted:  # a KeyboardInterrupt: pytest would end the session, not fail
        pytest.fail("the phase ran on past max_phase_time")
    finally:
        cell.close()
    step = res.practice[0]
    assert not step.success
    assert f"time-out after 1.0 s {ends}" in (step.cause or ""), step.cause
    assert step.sim_time_s == pytest.approx(1.0, abs=0.05)
