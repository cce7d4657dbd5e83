"""`skilllang run` / `compare` on bad input: clear messages and exit codes, never a traceback."""

from __future__ import annotations

import sys

import pytest

from skilllang.cli import main

BAD = """skill bad
input Err: force_error(bolt_hand, z) in [-10 N 10 N] granularity 3
"""


@pytest.fixture
def bad_skill(tmp_path):
    path = tmp_path / "bad.skill"
    path.write_text(BAD)
    return path


@pytest.mark.parametrize("command", ["run", "compare"])
def test_malformed_skill_prints_diagnostics_and_exits_1(command, bad_skill, capsys) -> None:
    code = main([command, str(bad_skill)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith(f"{bad_skill}:2:")  # the documented format, no prefix before it
    assert "^" in err
    assert "Traceback" not in err


def test_missing_skill_file_exits_1(tmp_path, capsys) -> None:
    code = main(["run", str(tmp_path / "nope.skill")])
    assert code == 1
    assert "no such skill file" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["run"], ["run", "x.skill", "--practice", "0"],
                                  ["run", "x.skill", "--practice", "two"],
                                  ["compare", "x.skill", "--baseline", "lqr"]])
def test_usage_errors_exit_2(argv, capsys) -> None:
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_unknown_scenario_is_a_usage_error(capsys) -> None:
    code = main(["run", "skills/screw.skill", "--scenario", "no_such_scenario_xyz"])
    err = capsys.readouterr().err
    assert code == 2
    assert "no_such_scenario_xyz" in err and "Traceback" not in err


def test_vertices_of_another_skill_are_refused(tmp_path, capsys) -> None:
    from skilllang.fuzzy import save_vertices

    other = tmp_path / "other.json"
    save_vertices(other, "f" * 64, {"ZCtl": [[0.0]]})
    code = main(["run", "skills/screw.skill", "--load", str(other),
                 "--record", str(tmp_path / "r.rrd")])
    err = capsys.readouterr().err
    assert code == 1
    assert "another version of the skill" in err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's")
def test_gui_without_a_display_is_a_usage_error(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    rrd = tmp_path / "gui.rrd"
    code = main(["run", "skills/screw.skill", "--gui", "--record", str(rrd)])
    err = capsys.readouterr().err
    assert code == 2
    assert "skilllang run: --gui: the PyBullet GUI needs a display" in err
    assert "internal error" not in err and "Traceback" not in err
