"""docs/tutorial.md stays true: its skill compiles as shown and runs as the text says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from skilllang.cli import main
from skilllang.compile import compile_source
from skilllang.syntax import parse
from skilllang.syntax.diagnostics import SkillErrors
from skilllang.syntax.fmt import format_skill

TUTORIAL = Path(__file__).resolve().parent.parent / "docs" / "tutorial.md"
DOC = TUTORIAL.read_text(encoding="utf-8")
SKILL = re.search(r"```skill\n(.*?)```", DOC, re.S).group(1)  # type: ignore[union-attr]


def block_after(marker: str) -> str:
    """The fenced block that follows the line `marker` in the tutorial."""
    rest = DOC[DOC.index(marker):]
    return re.search(r"```\n(.*?)```", rest, re.S).group(1)  # type: ignore[union-attr]


def test_the_tutorials_skill_is_canonical_and_compiles_without_warnings() -> None:
    assert format_skill(parse(SKILL, "press.skill")) == SKILL
    program = compile_source(SKILL, "press.skill")
    assert not program.warnings
    assert program.curriculum[0].settle and program.curriculum[0].repeat == 6


def test_the_tutorials_mistakes_give_the_errors_it_shows() -> None:
    bad = (SKILL.replace("until force(bolt_hand, z) < -1 N", "until force(bolt_hand, z) < -1 mm")
           .replace("using ZCtl\n", "using ZCtrl\n"))
    with pytest.raises(SkillErrors) as info:
        compile_source(bad, "press.skill")
    shown = block_after("Write `-1 mm` for")
    rendered = info.value.render()
    assert rendered.strip() == "\n".join(shown.splitlines()[1:]).strip()  # after the $ line


def test_the_tutorials_runs_and_export_print_what_it_shows(tmp_path, capsys) -> None:
    skill = tmp_path / "press.skill"
    skill.write_text(SKILL)
    vertices = tmp_path / "press.vertices.json"
    out = io.StringIO()
    with contextlib.chdir(tmp_path), contextlib.redirect_stdout(out):
        code = main(["run", "press.skill", "--save", str(vertices),
                     "--record", str(tmp_path / "press.rrd")])
    assert code == 0
    shown = block_after("## 4. Run it").splitlines()
    got = out.getvalue().splitlines()
    def rows(lines: list[str]) -> list[str]:
        return [ln.rstrip() for ln in lines if re.match(r"\s+\d+ ", ln)]

    assert rows(got) == rows(shown) and len(rows(got)) == 5  # 4 of 6 learn_z steps, then main
    note = next(ln for ln in shown if ln.startswith("note: "))
    assert note in got

    # section 7: a --load of the finished plan's file runs the main task once more, as step 5
    more = io.StringIO()
    with contextlib.chdir(tmp_path), contextlib.redirect_stdout(more):
        code = main(["run", "press.skill", "--load", str(vertices),
                     "--record", "runs/press-2.rrd"])
    assert code == 0
    shown = block_after("numbered on from the five steps saved").splitlines()[1:]
    assert more.getvalue().splitlines() == [ln.rstrip() for ln in shown]
    capsys.readouterr()
    with contextlib.chdir(tmp_path):
        assert main(["export", "press.skill", "--vertices", "press.vertices.json",
                     "-o", "press_learned.skill"]) == 0
    shown = block_after("To make the vertices part of the skill itself").splitlines()[1:]
    assert capsys.readouterr().err.splitlines() == shown


def test_the_tutorials_warning_is_the_one_it_shows(tmp_path, capsys) -> None:
    path = tmp_path / "press.skill"
    path.write_text(SKILL.replace("        until force(bolt_hand, z) < -1 N as contact\n", ""))
    assert main(["check", str(path)]) == 0
    out, err = capsys.readouterr()
    shown = block_after("Leave out the\napproach's `until` line")
    assert (err + out).replace(str(path), "press.skill") == shown.split("\n", 1)[1]
