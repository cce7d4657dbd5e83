"""`skilllang scenarios`: the shipped scenarios, and one scenario's parameters and ranges."""

from __future__ import annotations

import json
import tomllib

import pytest
from test_e2e_screw import cli_json  # the CLI's one JSON object, parsed

from skilllang.cell import named_scenario, scenario_names
from skilllang.cell.description import data_dir
from skilllang.cell.scenario import PARAMS, RANGES
from skilllang.cli import main


def test_the_listing_names_every_shipped_scenario_with_its_task_and_settings(capsys) -> None:
    code, doc = cli_json(["scenarios", "--json"])
    assert code == 0
    assert [s["name"] for s in doc["scenarios"]] == scenario_names()
    for s in doc["scenarios"]:
        raw = tomllib.loads((data_dir() / "scenarios" / f"{s['name']}.toml").read_text())
        assert s["task"] == raw["task"] and s["params"] == raw.get("params", {})
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    offset = next(ln for ln in lines if ln.startswith("offset_2mm "))
    assert offset.split() == ["offset_2mm", "screw", "grasp_offset_mm=2"]


def test_one_scenario_lists_every_parameter_with_its_value_default_and_range(capsys) -> None:
    code, doc = cli_json(["scenarios", "offset_2mm", "--json"])
    assert code == 0 and doc["name"] == "offset_2mm" and doc["task"] == "screw"
    assert list(doc["params"]) == list(PARAMS)
    for name, row in doc["params"].items():
        assert row["default"] == PARAMS[name][0] and row["range"] == list(RANGES[name])
    assert doc["params"]["grasp_offset_mm"]["value"] == 2.0
    assert doc["params"]["grasp_tilt_deg"]["value"] == 0.0
    assert main(["scenarios", "offset_2mm"]) == 0
    out = capsys.readouterr().out
    row = next(ln for ln in out.splitlines() if ln.startswith("grasp_offset_mm "))
    assert row.split()[:5] == ["grasp_offset_mm", "2", "*", "0", "[0,"]  # * = not the default
    tilt = next(ln for ln in out.splitlines() if ln.startswith("grasp_tilt_deg "))
    assert "*" not in tilt.split()[:3]
    # the screw scene has no ledge: its parameters are named once, after the table
    assert not any(ln.startswith("ledge_mass_kg ") for ln in out.splitlines())
    assert ("not used by the screw scene: bar_friction, slot_clearance_mm, ledge_mass_kg, "
            "ledge_start_height_mm") in out
    assert [n for n, r in doc["params"].items() if not r["used"]] == [
        "bar_friction", "slot_clearance_mm", "ledge_mass_kg", "ledge_start_height_mm"]


def test_set_and_a_file_give_the_scenario_a_run_would_get(tmp_path) -> None:
    code, doc = cli_json(["scenarios", "default", "--set", "grasp_tilt_deg=3", "--json"])
    assert code == 0 and doc["name"] == "default+grasp_tilt_deg=3"
    assert doc["params"]["grasp_tilt_deg"]["value"] == 3.0
    scene = tmp_path / "mine.toml"
    scene.write_text('name = "mine"\ntask = "grind"\n\n[params]\nbar_friction = 0.5\n')
    code, doc = cli_json(["scenarios", str(scene), "--json"])
    assert code == 0 and (doc["name"], doc["task"]) == ("mine", "grind")
    assert doc["params"]["bar_friction"]["value"] == 0.5
    # the same values the cell would be reset with
    assert named_scenario("grind").params["bar_friction"] != 0.5


def test_an_unknown_scenario_or_setting_is_a_usage_error(capsys) -> None:
    assert main(["scenarios", "defualt"]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'defualt'" in err and "Traceback" not in err
    assert main(["scenarios", "default", "--set", "grasp_tilt=3"]) == 2
    assert "did you mean grasp_tilt_deg?" in capsys.readouterr().err
    assert main(["scenarios", "default", "--set", "grasp_tilt_deg=90"]) == 2
    assert "outside [0, 30]" in capsys.readouterr().err
    assert main(["scenarios", "--set", "grasp_tilt_deg=3"]) == 2
    assert "--set needs a scenario" in capsys.readouterr().err


def test_a_scenario_says_what_its_scene_holds_and_how_the_tools_face(capsys) -> None:
    """The frames a skill's author needs, checked against the cell itself at reset."""
    import numpy as np

    from skilllang.cell import PyBulletCell

    code, doc = cli_json(["scenarios", "transport", "--json"])
    assert code == 0 and "ledge" in doc["scene"] and "N along world -y" in doc["scene"]
    with PyBulletCell() as cell:
        cell.reset(named_scenario("transport"), 0)
        for arm in cell.arms:
            # the tools start off their targets by the arms' tracking error (0.05 deg per
            # joint: 0.11 and 0.21 deg here), the scene's frames hold to within it
            rot = np.asarray(cell.state(arm).tool_rotation)
            assert rot[:, 0] == pytest.approx([0, -1, 0], abs=1e-2)  # N along world -y
            assert rot[:, 1] == pytest.approx([-1, 0, 0], abs=1e-2)  # O along world -x
            assert rot[:, 2] == pytest.approx([0, 0, -1], abs=1e-2)  # A down
        cell.reset(named_scenario("default"), 0)  # screw: "N is world +x, O world -y"
        rot = np.asarray(cell.state("bolt_hand").tool_rotation)
        assert rot[:, 0] == pytest.approx([1, 0, 0], abs=1e-3)
        assert rot[:, 1] == pytest.approx([0, -1, 0], abs=1e-3)
    assert main(["scenarios", "default"]) == 0
    assert "The bolt-hand holds a bolt" in capsys.readouterr().out


@pytest.mark.parametrize("setting", ["grasp_tilt=3", "grasp_tilt_deg=90"])
def test_a_bad_setting_reads_as_run_says_it(setting, tmp_path, capsys) -> None:
    """scenarios said `scenario 'default': ...` where run says `--set: scenario 'default':
    ...`: the option at fault was not named."""
    skill = tmp_path / "s.skill"
    skill.write_text("skill s\nscenario default\ntask t\n    wait for 0.1 s\nmain t\n")
    assert main(["run", str(skill), "--set", setting]) == 2
    ran = capsys.readouterr().err
    assert main(["scenarios", "default", "--set", setting]) == 2
    listed = capsys.readouterr().err
    assert listed.startswith("skilllang scenarios: --set: scenario 'default': ")
    assert listed.removeprefix("skilllang scenarios: ") == ran.removeprefix("skilllang run: ")


def test_a_key_set_twice_takes_the_last_value(capsys) -> None:
    """docs/running.md: a script may append an override to a command that sets the key."""
    assert main(["scenarios", "default", "--set", "sensor_noise_n=1", "--set",
                 "sensor_noise_n=2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["name"] == "default+sensor_noise_n=2"
    assert doc["params"]["sensor_noise_n"]["value"] == 2


def test_a_directory_for_a_scenario_is_named_as_one(tmp_path, monkeypatch, capsys) -> None:
    """It read `unknown scenario '/tmp/...'; known: ...`, as if a name were misspelt; a
    directory named like a shipped scenario does not hide the scenario."""
    assert main(["scenarios", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (f"skilllang scenarios: {tmp_path}: is a directory, "
                                       "not a scenario file\n")
    (tmp_path / "default").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "default"]) == 0
    assert capsys.readouterr().out.startswith("scenario default: builds the screw scene")
