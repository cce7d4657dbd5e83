"""`run --load` continues a saved run: its practice plan, its stages' settling and every
controller's rate schedule go on where the saved run stopped, to the bit (on the real cell)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skilllang.cli import main
from skilllang.compile import compile_source
from skilllang.fuzzy import load_vertex_file, save_vertices
from skilllang.runtime import practice_plan
from skilllang.runtime.plan import ProgressError, progress_record, restore_history

# Two controllers on short holds in free air (0.2 s a step, so the test takes seconds): stage
# a teaches ZCtl and settles after two steps (the free-air error hardly falls), stage b
# teaches XCtl twice, then the main task teaches both. Both rates halve every step their
# controller learns in, so a resumed step whose schedule started afresh learns at another rate.
SKILL = """skill resume
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos
input FxErr: force_error(bolt_hand, x) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm
output MoveX: translate(bolt_hand, x) in mm
    singletons Left = -0.1 mm, Still = 0 mm, Right = 0.1 mm
controller ZCtl: MoveZ from FzErr
    IF FzErr IS Neg THEN MoveZ Down
    IF FzErr IS Zero THEN MoveZ Stay
    IF FzErr IS Pos THEN MoveZ Up
    learn rule a rate 0.01 mm/N halve every 1 steps
controller XCtl: MoveX from FxErr
    IF FxErr IS Neg THEN MoveX Left
    IF FxErr IS Zero THEN MoveX Still
    IF FxErr IS Pos THEN MoveX Right
    learn rule a rate 0.01 mm/N halve every 1 steps
task soft
    hold bolt_hand for 0.2 s force z = -1 N using ZCtl
task firm
    hold bolt_hand for 0.2 s force z = -2 N force x = 0.5 N using ZCtl, XCtl
curriculum
    stage a: task soft learn ZCtl repeat 4 until settled
    stage b: task firm learn XCtl repeat 2
main firm
"""


def run_json(argv: list[str], capsys) -> tuple[int, dict, str]:
    code = main([*argv, "--json"])
    out, err = capsys.readouterr()
    return code, json.loads(out), err


def run_and_save(steps: int, skill: Path, tmp_path: Path, capsys) -> Path:
    """The vertex file of a run of the first `steps` practice steps."""
    saved = tmp_path / "v.json"
    assert main(["run", str(skill), "--practice", str(steps), "--save", str(saved),
                 "--record", str(tmp_path / "a.rrd")]) == 0
    capsys.readouterr()
    return saved


@pytest.fixture(scope="module")
def skill(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("resume") / "resume.skill"
    path.write_text(SKILL)
    return path


@pytest.fixture(scope="module")
def whole_run(skill: Path) -> tuple[dict, dict]:
    """One sitting of six steps (a, a, b, b, main, main): its --json summary and vertex file."""
    import contextlib
    import io

    saved = skill.parent / "whole.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["run", str(skill), "--practice", "6", "--save", str(saved), "--json",
                     "--record", str(skill.parent / "whole.rrd")])
    assert code == 0
    return json.loads(out.getvalue()), json.loads(saved.read_text())


def test_four_sittings_give_the_steps_and_vertices_of_one(skill, whole_run, tmp_path,
                                                          capsys) -> None:
    """2 steps, then 1 (stage a settled in the first sitting: b follows, with XCtl's rate
    halved once it has learned in one step), then the rest of the default plan (b, main), then
    the default again after a finished plan (one more main step): every step as in the one
    sitting of 6, and the last file's vertices and progress the same to the bit."""
    whole, whole_file = whole_run
    assert [p["stage"] for p in whole["practice"]] == ["a", "a", "b", "b", "main", "main"]
    saved = tmp_path / "v.json"
    ran: list[dict] = []
    for extra in (["--practice", "2"], ["--load", str(saved), "--practice", "1"],
                  ["--load", str(saved)], ["--load", str(saved)]):
        code, doc, err = run_json(["run", str(skill), *extra, "--save", str(saved),
                                   "--record", str(tmp_path / f"{len(ran)}.rrd")], capsys)
        assert code == 0, err
        assert doc["resumed_after"] == len(ran)
        ran += doc["practice"]
    assert [p["index"] for p in ran] == list(range(6))
    assert ran == whole["practice"]  # every figure of every step, exactly
    final = json.loads(saved.read_text())
    assert final["controllers"] == whole_file["controllers"]
    assert final["progress"] == whole_file["progress"]
    assert final["progress"]["steps"] == 6
    assert final["progress"]["experience"] == {"ZCtl": 4, "XCtl": 4}


def test_vertices_only_starts_the_plan_and_the_rates_afresh(skill, whole_run, tmp_path,
                                                           capsys) -> None:
    """--vertices-only is the old --load: the saved run's vertices, the plan from stage a."""
    whole, _ = whole_run
    saved = run_and_save(2, skill, tmp_path, capsys)
    code, doc, _ = run_json(["run", str(skill), "--load", str(saved), "--vertices-only",
                             "--practice", "1", "--record", str(tmp_path / "b.rrd")], capsys)
    assert code == 0 and doc["resumed_after"] == 0
    step = doc["practice"][0]
    assert (step["index"], step["stage"]) == (0, "a")
    # stage a again, at the full rate, from the learned vertices: not the first sitting's
    # first step, and not the step the saved run would have taken next (stage b)
    assert step["mse_force_n2"] != whole["practice"][0]["mse_force_n2"]
    assert whole["practice"][2]["stage"] == "b"


def test_a_file_saved_before_the_progress_was_kept_loads_from_the_plans_start(
        skill, tmp_path, capsys) -> None:
    saved = run_and_save(2, skill, tmp_path, capsys)
    new = json.loads(saved.read_text())
    old = {k: v for k, v in new.items() if k != "progress"} | {"version": 1}
    old_file = tmp_path / "old.json"
    old_file.write_text(json.dumps(old, indent=1))
    code, doc, err = run_json(["run", str(skill), "--load", str(old_file), "--practice", "1",
                               "--record", str(tmp_path / "b.rrd")], capsys)
    assert code == 0, err
    assert "does not record how far its practice went" in err
    code, same, _ = run_json(["run", str(skill), "--load", str(saved), "--vertices-only",
                              "--practice", "1", "--record", str(tmp_path / "c.rrd")], capsys)
    assert code == 0
    assert doc["practice"] == same["practice"]  # the vertices, as today; the plan from stage a
    assert doc["practice"][0]["stage"] == "a"


def saved_after(skill: Path, steps: int, path: Path) -> dict:
    """A vertex file as `run --practice steps --save` writes it, without running: the plan's
    first steps, each with the same error (stage a settles after two)."""
    program = compile_source(skill.read_text(), str(skill))
    plan = practice_plan(program, steps)
    mse = {"bolt_hand.z": 1.0, "bolt_hand.x": 0.25}
    vertices = {n: s.controller.vertices for n, s in program.controllers.items()}
    save_vertices(path, program.source_hash, vertices, meta={"skill": str(skill)},
                  progress=progress_record(program, [(p, mse) for p in plan]))
    return json.loads(path.read_text())


@pytest.mark.parametrize("spoil, says", [
    (lambda p: "two steps", "its practice progress is not an object"),
    (lambda p: p | {"steps": 3}, "'steps' is 3, but 'plan' has 2"),
    (lambda p: p | {"steps": "2"}, "'steps' is '2', but 'plan' has 2"),
    (lambda p: p | {"plan": p["plan"][:1]}, "'steps' is 2, but 'plan' has 1"),
    (lambda p: p | {"plan": [p["plan"][0], p["plan"][0] | {"stage": "b", "stage_index": 1}]},
     "step 1 is 'b' (stage 1, task 'soft', learning ['ZCtl']), but the skill's plan has 'a' "
     "there (stage 0, task 'soft', learning ['ZCtl'])"),
    (lambda p: p | {"plan": [p["plan"][0] | {"task": "firm"}, p["plan"][1]]},
     "step 0 is 'a' (stage 0, task 'firm', learning ['ZCtl']), but the skill's plan has"),
    (lambda p: p | {"plan": [p["plan"][0], p["plan"][1] | {"mse_force_n2": {"bolt_hand.z": -1}}]},
     "step 1's mse_force_n2['bolt_hand.z'] is -1, not a finite number >= 0"),
    (lambda p: p | {"plan": [p["plan"][0], p["plan"][1] | {"mse_force_n2": [1.0]}]},
     "step 1's mse_force_n2 is not an object of numbers"),
    (lambda p: p | {"experience": {"ZCtl": 0, "XCtl": 0}},
     "'experience' is {'ZCtl': 0, 'XCtl': 0}, but the plan's steps give"),
])
def test_a_corrupt_progress_is_one_line_and_exit_1(skill, tmp_path, capsys, spoil,
                                                   says) -> None:
    path = tmp_path / "v.json"
    doc = saved_after(skill, 2, path)
    doc["progress"] = spoil(doc["progress"])
    path.write_text(json.dumps(doc))
    rrd = tmp_path / "r.rrd"
    code = main(["run", str(skill), "--load", str(path), "--record", str(rrd)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and err.startswith(f"skilllang run: {path}: corrupt vertex "
                                                   "file (")
    assert says in err, err
    assert not rrd.exists()  # refused before the run
    # the vertices alone are still usable, as --vertices-only asks (and export takes them)
    if isinstance(doc["progress"], dict):
        program = compile_source(SKILL, str(skill))
        assert load_vertex_file(path, program.source_hash).progress == doc["progress"]


def test_vertices_only_without_load_is_a_usage_error(skill, capsys) -> None:
    for command in ("run", "sweep"):
        assert main([command, str(skill), "--vertices-only"]) == 2
        assert "--vertices-only says how to use --load's file: it needs --load" in (
            capsys.readouterr().err)


def test_sweep_load_continues_each_seed_as_run_load_does(skill, whole_run, tmp_path,
                                                        capsys) -> None:
    whole, _ = whole_run
    saved = run_and_save(3, skill, tmp_path, capsys)
    code, doc, err = run_json(["sweep", str(skill), "--seeds", "0", "--load", str(saved),
                               "--practice", "1"], capsys)
    assert code == 0, err
    assert doc["runs"][0]["practice"] == whole["practice"][3:4]  # seed 0 is run's seed
    assert [(s["index"], s["stage"]) for s in doc["steps"]] == [(3, "b")]


def test_export_says_the_progress_stays_behind(skill, tmp_path, capsys) -> None:
    path = tmp_path / "v.json"
    saved_after(skill, 2, path)
    assert main(["export", str(skill), "--vertices", str(path),
                 "-o", str(tmp_path / "learned.skill")]) == 0
    err = capsys.readouterr().err
    assert (f"note: {path} also records how far its practice went (2 practice steps); the "
            "exported skill keeps the vertices only") in err


def test_restore_history_gives_the_plans_own_steps(skill) -> None:
    program = compile_source(SKILL, str(skill))
    plan = practice_plan(program, 3)
    settles = [{"bolt_hand.z": 1.0}, {"bolt_hand.z": 0.99}, {"bolt_hand.x": 0.2}]
    record = progress_record(program, list(zip(plan[:2], settles[:2], strict=True)))
    history = restore_history(program, json.loads(json.dumps(record)))
    assert [p for p, _ in history] == plan[:2]
    # stage a settled (0.99 is less than 5% below 1.0): the plan goes on with stage b, whose
    # XCtl starts its schedule at 0; the display's total counts the loaded steps too
    assert [s.stage for s in practice_plan(program, 2, history)] == ["a", "a", "b", "b"]
    assert [s.stage for s in practice_plan(program, None, history)] == ["a", "a", "b", "b",
                                                                         "main"]
    # a plan without its progress counts from its start: stage a is not known to settle
    assert [s.stage for s in practice_plan(program, None)][:4] == ["a"] * 4
    done = history + [(practice_plan(program, 5, history)[k], {"bolt_hand.x": 0.2})
                      for k in (2, 3, 4)]
    # the default plan was finished: the main task once more
    assert [s.stage for s in practice_plan(program, None, done)][5:] == ["main"]
    with pytest.raises(ProgressError):
        restore_history(program, record | {"experience": {}})
    with pytest.raises(ValueError, match="at least 1"):  # not "no steps after the history"
        practice_plan(program, 0, history)
