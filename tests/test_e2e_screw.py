"""End-to-end: `skilllang run skills/screw.skill` on the real PyBullet cell, read back.

One module-scoped CLI run (curriculum, then the main task) serves most assertions; the learning
and off-centre checks add a run each. The measured figures behind the thresholds are in
docs/running.md, "Measured figures and known limits".
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest
from ground_truth import run_with_truth
from test_sequences import line_of

from skilllang.cell.thread import STATE_CODE
from skilllang.cli import main
from skilllang.cli.run_commands import new_cell
from skilllang.compile import compile_file
from skilllang.fuzzy import load_vertices
from skilllang.record import load_recording
from skilllang.runtime import RunOptions, fuzzy_laws, run_program

pytestmark = pytest.mark.slow  # end-to-end runs on the real cell: -m 'not slow' skips them

ROOT = Path(__file__).resolve().parent.parent
SCREW = ROOT / "skills" / "screw.skill"
SCREW_TEXT = SCREW.read_text(encoding="utf-8")


def cli_json(argv: list[str]) -> tuple[int, dict]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, json.loads(out.getvalue())


@pytest.fixture(scope="module")
def screw_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("screw")
    rrd, vertices = tmp / "screw.rrd", tmp / "screw.vertices.json"
    code, doc = cli_json(["run", str(SCREW), "--json", "--record", str(rrd), "--save",
                          str(vertices)])
    return code, doc, rrd, vertices


def main_step(doc: dict) -> dict:
    return doc["practice"][-1]


def test_screw_turns_the_bolt_to_seating_with_regrasps(screw_run) -> None:
    _, doc, _, _ = screw_run
    step = main_step(doc)
    assert step["task"] == "screw"
    labels = [e["label"] for e in step["events"]]
    for label in ("contact", "in_hole", "notch", "regrasp"):
        assert label in labels, labels
    assert step["regrasps"] >= 1
    # ground truth of the cell (never used for control): the head reached the block face
    assert step["diagnostics"]["thread.state_code"] == STATE_CODE["seated"]


def test_small_turns_ends_on_its_check_of_the_tip_in_the_mouth(screw_run) -> None:
    _, doc, _, _ = screw_run
    step = next(s for s in doc["practice"] if s["task"] == "small_turns")
    assert step["success"], step["cause"]
    assert [e["label"] for e in step["events"]][-1] == "in_mouth"
    assert step["diagnostics"]["thread.state_code"] == STATE_CODE["on_start"]


def test_screw_run_ends_on_the_seating_impulse(screw_run) -> None:
    code, doc, _, _ = screw_run
    assert code == 0, doc["cause"]
    assert doc["success"] is True
    assert "seated" in [e["label"] for e in main_step(doc)["events"]]


def test_screw_run_stays_within_the_safety_limits(screw_run) -> None:
    _, doc, _, _ = screw_run
    cell = new_cell()
    try:
        limit = cell.safety.max_force
    finally:
        cell.close()
    for step in doc["practice"]:
        assert "limit" not in (step["cause"] or "")
        for arm in step["per_arm"].values():
            # desired forces are a few N, so the peak error bounds the peak force
            assert np.linalg.norm(list(arm["peak_force_error_n"].values())) < limit


def test_screw_json_shape(screw_run) -> None:
    code, doc, rrd, _ = screw_run
    assert code == (0 if doc["success"] else 1)
    assert doc["recording"] == str(rrd)
    assert [s["stage"] for s in doc["practice"]][:3] == [
        "approach_direction", "normal_orientation", "screwing_motions"]
    for step in doc["practice"]:
        for key in ("success", "regrasps", "sim_time_s"):
            assert key in step
        for key in ("rms_force_error_n", "peak_force_error_n"):
            assert set(step[key]) == {"x", "y", "z"}
            assert all(np.isfinite(v) for v in step[key].values())


def test_screw_recording_holds_the_run(screw_run) -> None:
    _, doc, rrd, _ = screw_run
    rec = load_recording(rrd)
    entities = rec.entity_paths()
    for entity in ("arms/bolt_hand/force/z", "arms/bolt_hand/force_error/x",
                   "controllers/ZCtl/output", "events", "cell/parts\\/bolt\\/head"):
        assert entity in entities, sorted(entities)[:60]
    labels = [e.label for e in rec.events()]
    assert labels == [e["label"] for s in doc["practice"] for e in s["events"]]
    # a controller's output is recorded only where it is active: RCtl turns nothing in the
    # second curriculum stage (X and Y learn in the thread start), ZCtl holds the force there
    assert len(rec.scalars("controllers/RCtl/output").in_practice(1)) == 0
    z1 = rec.scalars("controllers/ZCtl/output").in_practice(1)
    assert 0 < len(z1) < doc["practice"][1]["cycles"]  # not during the approach's free flight
    # Fig. 4a: one mean-squared force error per practice step and axis, the run's own values
    mse = rec.mse_force()
    assert set(mse["bolt_hand.z"]) == set(range(len(doc["practice"])))
    for step in doc["practice"]:
        rms = step["per_arm"]["bolt_hand"]["rms_force_error_n"]["z"]
        assert mse["bolt_hand.z"][step["index"]] == pytest.approx(rms**2)
    # the recorded force error along z over the last step holds the RMS of the summary, which
    # leaves out the cycles from each re-grasp's opening to its re-closing
    last = len(doc["practice"]) - 1
    step = main_step(doc)
    fz = rec.scalars("arms/bolt_hand/force_error/z").in_practice(last)
    assert len(fz) == step["cycles"]
    events = [e for e in rec.events() if e.practice == last and e.label == "regrasp"]
    opened = [e.time for e in events if "opens" in e.message]
    closed = [e.time for e in events if "re-grasped" in e.message]
    assert len(opened) == len(closed) == step["regrasps"] >= 1
    regrasping = np.zeros(len(fz), dtype=bool)
    for t0, t1 in zip(opened, closed, strict=True):
        regrasping |= (fz.sim_time >= t0) & (fz.sim_time < t1)
    assert regrasping.sum() == step["regrasp_cycles"]
    rms = float(np.sqrt(np.mean(np.square(fz.values[~regrasping]))))
    assert rms == pytest.approx(step["per_arm"]["bolt_hand"]["rms_force_error_n"]["z"], rel=1e-6)
    # with open fingers the push is missing (error ~ +4 N): counted, it would swamp the RMS
    assert float(np.sqrt(np.mean(np.square(fz.values[regrasping])))) > 2.0 * rms


def test_vertices_of_completed_steps_are_saved(screw_run) -> None:
    _, doc, _, vertices = screw_run
    program = compile_file(SCREW)
    loaded = load_vertices(vertices, program.source_hash)
    assert set(loaded) == set(program.controllers)
    assert np.abs(loaded["XCtl"]).max() > 0.0  # the curriculum taught X from nothing
    assert doc["vertices_saved"] == str(vertices)


def test_recording_holds_each_controllers_curve_after_each_step(screw_run) -> None:
    """Fig. 4b for one-input controllers: the output curve after every practice step; the last
    one is the saved, learned controller."""
    _, doc, rrd, vertices = screw_run
    program = compile_file(SCREW)
    learned = load_vertices(vertices, program.source_hash)
    rec = load_recording(rrd)
    last = len(doc["practice"]) - 1
    for name, spec in program.controllers.items():
        curves = rec.surfaces(name)
        assert set(curves) == set(range(len(doc["practice"]))), name
        curve = curves[last]
        assert curve.x_name == spec.inputs[0].name and curve.z.shape == (1, curve.x.size)
        law = fuzzy_laws(program, learned)[name]
        expected = law.controller.evaluate_batch(curve.x[:, None])
        np.testing.assert_allclose(curve.z[0], expected, rtol=0, atol=1e-12)
    # the curriculum taught X from zero vertices: its first and last curves differ
    assert not np.allclose(rec.surfaces("XCtl")[0].z, rec.surfaces("XCtl")[last].z)


def screw_in_rms(step: dict, axes: str = "xy") -> float:
    """RMS force error over the given axes and the force-controlled cycles of the screw-in
    phases (the main task's two: threading in, then seating; stage 1's one turn in; re-grasps
    left out)."""
    phases = [p for name, p in step["phases"].items() if name.startswith("screw_in")]
    assert len(phases) == (2 if step["task"] == "screw" else 1), list(step["phases"])
    cycles = sum(p["cycles"] for p in phases)
    mse = sum(p["cycles"] * sum(p["rms_force_error_n"][a] ** 2 for a in axes)
              for p in phases) / cycles
    return float(np.sqrt(mse))


def screw_in_cross_rms(step: dict) -> float:
    """RMS cross force (x, y) over the screw-in phases."""
    return screw_in_rms(step, "xy")


def cell_scenario(name: str):
    from skilllang.cell import load_scenario

    return load_scenario(name)


@pytest.fixture(scope="module")
def off_centre() -> tuple[int, dict]:
    """compare on the 2 mm off-centre grasp: the skill (curriculum, main) and no force control."""
    return cli_json(["compare", str(SCREW), "--baseline", "none", "--scenario", "offset_2mm",
                     "--json"])


@pytest.fixture(scope="module")
def from_scratch() -> dict:
    """The main task on offset_2mm as the very first practice step, from the skill's initial
    vertices (zero for X and Y), learning as it goes: no curriculum."""
    program = compile_file(SCREW)
    first = dataclasses.replace(program, curriculum=())
    cell = new_cell()
    try:
        res = run_program(first, cell, cell_scenario("offset_2mm"), RunOptions(practice=1),
                          fuzzy_laws(first))
    finally:
        cell.close()
    return res.practice[0].to_dict()


def test_off_centre_grasp_fails_without_force_control(off_centre) -> None:
    _, doc = off_centre
    base = doc["baseline"]
    print("2 mm off-centre, no force control:", base["cause"])
    assert base["controller"] == "none"
    assert base["success"] is False


def test_off_centre_grasp_succeeds_with_force_control(off_centre) -> None:
    code, doc = off_centre
    skill = doc["skill"]
    assert skill["success"] is True, skill["cause"]
    assert skill["practice"][-1]["regrasps"] >= 1
    assert code == 0


def test_curriculum_cuts_the_cross_force_of_the_first_practice_step_by_70_percent(
        off_centre) -> None:
    """The issue's learning target on one run from zero vertices: the first practice step
    (stage 1, seed 001's approach direction: Z learns, X and Y cannot compensate yet) against
    the main task after the curriculum has run once."""
    steps = off_centre[1]["skill"]["practice"]
    assert steps[0]["stage"] == "approach_direction" and steps[-1]["task"] == "screw"
    before, after = screw_in_cross_rms(steps[0]), screw_in_cross_rms(steps[-1])
    print(f"offset_2mm, RMS cross force in screw_in: first practice step {before:.3f} N, "
          f"after the curriculum {after:.3f} N ({100 * (1 - after / before):.0f}% lower)")
    assert after <= 0.3 * before


def test_curriculum_ends_with_a_lower_force_error_than_learning_from_scratch(
        off_centre, from_scratch) -> None:
    """Against the main task learned in one go from zero vertices (rule (c) learns fast): the
    curriculum's screw-in has a lower force error over x, y and z as well."""
    after = off_centre[1]["skill"]["practice"][-1]
    print(f"offset_2mm, RMS force error x/y/z in screw_in: from scratch "
          f"{screw_in_rms(from_scratch, 'xyz'):.3f} N (cross {screw_in_cross_rms(from_scratch):.3f}"
          f" N), after the curriculum {screw_in_rms(after, 'xyz'):.3f} N (cross "
          f"{screw_in_cross_rms(after):.3f} N)")
    assert from_scratch["success"]
    assert screw_in_rms(after, "xyz") < screw_in_rms(from_scratch, "xyz")


def test_curriculum_lowers_the_cross_force_below_learning_from_scratch(
        off_centre, from_scratch) -> None:
    """The curriculum is worth running: its main step's cross force is lower than that of the
    main task learned in one go from zero vertices."""
    after = off_centre[1]["skill"]["practice"][-1]
    assert screw_in_cross_rms(after) < screw_in_cross_rms(from_scratch)


def test_a_bolt_that_jams_early_is_a_failure_not_a_seating() -> None:
    """Grasped 4.5 deg obliquely, the bolt jams about one turn into the thread; the torque
    impulse of the jam is not taken for the seating (the thread-in phase's fail guard wins
    over the task's terminate), and the cell's ground truth agrees."""
    program = compile_file(SCREW)
    main_only = dataclasses.replace(program, curriculum=())
    base = cell_scenario("default")
    oblique = dataclasses.replace(base, name="oblique_4.5deg",
                                  params={**base.params, "grasp_tilt_deg": 4.5})
    cell = new_cell()
    try:
        res = run_program(main_only, cell, oblique, RunOptions(practice=1), fuzzy_laws(main_only))
        truth = cell.diagnostics()
    finally:
        cell.close()
    step = res.practice[0]
    assert not step.success
    thread_in = f"phase 'screw_in' (screw_in at {SCREW}:{line_of(SCREW_TEXT, '    screw_in ')}:5)"
    assert step.cause is not None and f"{thread_in}: fail guard 'jammed'" in step.cause \
        and "impulse torque(bolt_hand, z) < -0.25 N*m" in step.cause, step.cause
    assert truth["thread.state_code"] == STATE_CODE["jammed"]
    assert truth["thread.engaged_turns"] < 2.0  # far from the 5.5 turns of a seated bolt


def test_the_spiral_reaches_a_hole_centred_7_mm_off_on_uncertain() -> None:
    """`uncertain` seed 14: the grasp offset, the block's error and both hands' tracking error
    line up with the 2 mm move beside the hole and the hands' give under the contact, and the
    spiral is centred 6.8 mm off the hole. The 5 mm spiral never came within the chamfer's
    1.8 mm and ran out; the 7 mm one finds the hole on its way on, after the 26.2 s the 5 mm
    spiral took, and the first step goes one turn into the thread (the cell's ground truth)."""
    result, truths = run_with_truth(SCREW, seed=14, scenario="uncertain", practice=1)
    (step,), (truth,) = result.practice, truths
    assert step.success, step.cause
    assert truth.done, truth.why
    times = {e.label: e.time for e in step.events if e.label in ("contact", "in_hole")}
    assert times["in_hole"] - times["contact"] > 26.2  # found past the old radius


def test_abort_names_the_phase_keeps_the_recording_and_saves_nothing(tmp_path, capsys) -> None:
    """The bolt starts too high to reach the block: the first approach times out."""
    scenario = tmp_path / "miss.toml"
    scenario.write_text('name = "miss"\ntask = "screw"\n\n[params]\n'
                        "bolt_start_height_mm = 150.0\n")
    rrd, vertices = tmp_path / "miss.rrd", tmp_path / "miss.json"
    code = main(["run", str(SCREW), "--practice", "1", "--scenario", str(scenario), "--record",
                 str(rrd), "--save", str(vertices)])
    out, err = capsys.readouterr()
    assert code == 1
    # stage 1's task into_thread does find_notch, which does find_hole, where the approach is
    at = [f"{SCREW}:{line_of(SCREW_TEXT, f'    {written}', nth)}:5" for written, nth in
          (("approach ", 1), ("do find_hole", 1), ("do find_notch", 2))]
    assert (f"phase 'approach' (approach at {at[0]} in sequence find_hole, done by `do find_hole`"
            f" at {at[1]} in sequence find_notch, done by `do find_notch` at {at[2]}): fail guard "
            "'no_contact' fired") in err, err
    assert "Traceback" not in err
    assert f"recording: {rrd}" in out
    assert not vertices.exists()  # no practice step completed
    assert "abort" in [e.label for e in load_recording(rrd).events()]


def test_ctrl_c_closes_the_step_keeps_the_recording_and_saves_completed_steps(
        tmp_path, capsys, monkeypatch) -> None:
    """A KeyboardInterrupt 50 cycles into the second practice step (the real cell stepping):
    exit 130, the step is closed out as stopped, the first step's vertices are saved."""
    from skilllang.cli import run_commands

    def interrupting_cell(gui: bool = False):
        cell = new_cell(gui)
        step, resets = cell.step, []
        calls = {"n": 0}

        def reset(*args, **kwargs):
            resets.append(1)
            calls["n"] = 0
            return type(cell).reset(cell, *args, **kwargs)

        def stepped():
            calls["n"] += 1
            if len(resets) == 2 and calls["n"] == 50:
                raise KeyboardInterrupt
            step()

        cell.reset, cell.step = reset, stepped
        return cell

    monkeypatch.setattr(run_commands, "new_cell", interrupting_cell)
    rrd, vertices = tmp_path / "int.rrd", tmp_path / "int.json"
    code = main(["run", str(SCREW), "--record", str(rrd), "--save", str(vertices), "--json"])
    out, err = capsys.readouterr()
    assert code == 130
    assert "Traceback" not in err
    # thread_hold's 2 mm move takes 20 cycles: cycle 50 is in the approach
    assert "practice step 1 (normal_orientation), phase 'approach'" in err
    doc = json.loads(out)
    assert doc["interrupted"] is True and doc["success"] is False
    assert [p["success"] for p in doc["practice"]] == [True, False]
    assert doc["practice"][1]["interrupted"] is True
    assert 0.0 < doc["practice"][1]["sim_time_s"] < 1.0  # stopped after 50 cell steps
    saved = load_vertices(vertices, compile_file(SCREW).source_hash)
    initial = compile_file(SCREW).controllers["ZCtl"].controller.vertices
    assert not np.array_equal(saved["ZCtl"], initial)  # stage 0 taught Z, and it was kept
    rec = load_recording(rrd)
    aborts = [e for e in rec.events() if e.label == "abort"]
    assert [e.practice for e in aborts] == [1] and "interrupted" in aborts[0].message
    assert set(rec.practice_summaries()) == {0, 1}
