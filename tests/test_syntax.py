"""Parser tests: the AST of the example skills, spans, comments, and readable syntax errors."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from skilllang.syntax import SkillErrors, ast, parse
from skilllang.syntax.resources import data_candidates, data_path

REPO = Path(__file__).resolve().parents[1]
SKILLS = sorted((REPO / "skills").glob("*.skill"))
FIRST_LINE = re.compile(r"^.+:\d+:\d+: .+")

MINI = """\
skill mini  # a trailing comment
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = ?
controller ZCtl: MoveZ from FzErr
    IF FzErr IS Neg THEN MoveZ Down
    if FzErr is Zero then MoveZ IS Stay
task t
    approach bolt_hand speed 5 mm/s force z = -3 N using ZCtl
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s
"""


def syntax_error(text: str) -> str:
    with pytest.raises(SkillErrors) as info:
        parse(text, "bad.skill")
    return info.value.render()


@pytest.mark.parametrize("path", SKILLS, ids=lambda p: p.name)
def test_example_skills_parse(path: Path) -> None:
    file = parse(path.read_text(encoding="utf-8"), str(path))
    kinds = {type(it) for it in file.items}
    assert {ast.InputDecl, ast.OutputDecl, ast.ControllerDecl, ast.TaskDecl} <= kinds
    assert file.comments, "the example skills are commented"


def test_ast_shape_and_spans() -> None:
    file = parse(MINI, "mini.skill")
    inp = next(it for it in file.items if isinstance(it, ast.InputDecl))
    assert inp.name.text == "FzErr" and inp.name.span.line == 2 and inp.name.span.column == 7
    assert inp.signal.name.text == "force_error"
    assert [a.text for a in inp.signal.args] == ["bolt_hand", "z"]
    assert (inp.lo.value, inp.lo.unit, inp.hi.value) == (-10.0, "N", 10.0)
    out = next(it for it in file.items if isinstance(it, ast.OutputDecl))
    assert [s.value.text if s.value else None for s in out.singletons] == ["-0.1", "0", None]
    ctl = next(it for it in file.items if isinstance(it, ast.ControllerDecl))
    # lower-case keywords and FCL's `THEN Out IS Singleton` read the same
    assert [(r.conditions[0].term.text, r.output.text, r.singleton.text) for r in ctl.rules] == [
        ("Neg", "MoveZ", "Down"), ("Zero", "MoveZ", "Stay")]
    task = next(it for it in file.items if isinstance(it, ast.TaskDecl))
    phase = task.steps[0]
    assert isinstance(phase, ast.PhaseDecl) and phase.arm and phase.arm.text == "bolt_hand"
    assert [g.outcome for g in phase.guards] == ["done", "fail"]
    assert phase.guards[0].label and phase.guards[0].label.text == "contact"
    assert [(c.line, c.text) for c in file.comments] == [(1, "# a trailing comment")]


def test_keywords_are_free_as_names_where_no_keyword_fits() -> None:
    file = parse("task hold\n    hold bolt_hand for 1 s\nmain hold\n", "k.skill")
    task = file.items[0]
    assert isinstance(task, ast.TaskDecl) and task.name.text == "hold"


@pytest.mark.parametrize(
    ("text", "where", "words"),
    [
        ("skill", "bad.skill:1:6:", "expected a name"),
        ("input X: force(a) in [1 N 2 N]", "bad.skill:1:27:", "expected ','"),
        ("task t\n  approach bolt_hand until force(bolt_hand, z) <", "bad.skill:2:",
         "expected a number"),
        ("skill x $", "bad.skill:1:9: unexpected character '$'", "expected"),
        ("controller C: M from I\n  IF I IS A THEN", "bad.skill:2:", "expected a name"),
        ("task t\n  approach bolt_hand speed 5 mm/s bogus", "bad.skill:2:", "'speed'"),
    ],
)
def test_syntax_errors_read_like_words(text: str, where: str, words: str) -> None:
    message = syntax_error(text)
    first = message.splitlines()[0]
    assert FIRST_LINE.match(first) and first.startswith(where), message
    assert words in message
    assert "__ANON" not in message and "$END" not in message
    assert "^" in message.splitlines()[2]  # the caret under the source line


def test_caret_sits_under_the_offending_token() -> None:
    lines = syntax_error("skill ok\ninput X: force(a) in [1 N 2 N]").splitlines()
    source, caret = lines[1], lines[2]
    assert source.strip() == "input X: force(a) in [1 N 2 N]"
    assert source[caret.index("^")] == "2"


def test_non_utf8_reports_the_byte_position() -> None:
    with pytest.raises(SkillErrors) as info:
        parse(b"skill x\n# caf\xe9 \xff\n", "latin.skill")
    first = info.value.render().splitlines()[0]
    assert first.startswith("latin.skill:2:6: ") and "UTF-8" in first and "0xe9" in first


def test_data_lookup_prefers_the_installed_copy(tmp_path: Path) -> None:
    pkg, repo = tmp_path / "site" / "skilllang", tmp_path / "repo"
    assert data_candidates("grammar/skill.lark", pkg, repo) == (
        pkg / "_data" / "grammar" / "skill.lark", repo / "grammar" / "skill.lark")
    (repo / "grammar").mkdir(parents=True)
    (repo / "grammar" / "skill.lark").write_text("repo")
    assert data_path("grammar/skill.lark", pkg, repo) == repo / "grammar" / "skill.lark"
    (pkg / "_data" / "grammar").mkdir(parents=True)
    (pkg / "_data" / "grammar" / "skill.lark").write_text("wheel")
    assert data_path("grammar/skill.lark", pkg, repo).read_text() == "wheel"
    with pytest.raises(FileNotFoundError, match="tried"):
        data_path("grammar/missing.lark", pkg, repo)


def test_installed_layout_without_the_source_tree(tmp_path: Path) -> None:
    """The package copied as a wheel lays it out (force-include -> skilllang/_data) parses."""
    site = tmp_path / "site"
    shutil.copytree(REPO / "skilllang", site / "skilllang",
                    ignore=shutil.ignore_patterns("__pycache__", "_data"))
    shutil.copytree(REPO / "grammar", site / "skilllang" / "_data" / "grammar")
    shutil.copytree(REPO / "skills", site / "skilllang" / "_data" / "skills")
    code = ("import skilllang.syntax.resources as r, skilllang.syntax as s; "
            "p = r.data_path('grammar/skill.lark'); assert '_data' in str(p), p; "
            "s.parse(r.data_path('skills/screw.skill').read_text(), 'screw.skill'); print('ok')")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, env={"PYTHONPATH": str(site)}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_real_wheel_carries_the_grammar(tmp_path: Path) -> None:
    pytest.importorskip("hatchling")  # the build backend (installed by `make`)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                           "--no-build-isolation", "-w", str(tmp_path), str(REPO)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    import zipfile

    wheel = next(tmp_path.glob("skilllang-*.whl"))
    assert "skilllang/_data/grammar/skill.lark" in zipfile.ZipFile(wheel).namelist()


def test_pyproject_ships_the_data_where_the_lookup_looks() -> None:
    import tomllib

    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    include = config["tool"]["hatch"]["build"]["targets"]["wheel"]["force-include"]
    pkg = Path("skilllang")
    for folder in ("grammar", "skills"):
        installed, _repo = data_candidates(f"{folder}/x", pkg, Path("."))
        assert Path(include[folder]) == installed.parent


def test_a_keyword_never_matches_the_start_of_a_longer_word() -> None:
    message = syntax_error("task t\n    approach bolt_hand untill force(bolt_hand, z) < 1 N")
    assert message.startswith("bad.skill:2:24: unexpected 'untill' (did you mean 'until'?)")
    assert "did you mean 'approach'" in syntax_error("task t\n    aproach bolt_hand")
    assert "did you mean 'speed'" in syntax_error("task t\n    approach bolt_hand sped 5 mm/s")


def test_fcl_hedges_weights_and_or_get_an_explanation() -> None:
    rules = "output M: translate(bolt_hand, z) in mm singletons Up = 1 mm\ncontroller C: M from E\n"
    very = syntax_error(rules + "    IF E IS very Neg THEN M Up")
    assert very.startswith("bad.skill:3:13: unexpected 'very'") and "hedges" in very
    assert "partition of unity" in very
    assert "rule weights" in syntax_error(rules + "    IF E IS Neg THEN M Up WITH 0.5")
    assert "no OR" in syntax_error(rules + "    IF E IS Neg OR E IS Pos THEN M Up")


def test_unexpected_character_lists_what_the_parser_accepts_there() -> None:
    message = syntax_error("skill x $")
    assert "a new declaration" in message and "a name" not in message
    assert syntax_error("skill $").splitlines()[-1].strip() == "expected a name"


def test_an_axis_read_as_a_unit_is_explained() -> None:
    """`by x 60 y 20 mm`: the lexer takes `y` as the unit of 60, so the parser trips on 20."""
    with pytest.raises(SkillErrors) as info:
        parse("skill m\ntask t\n    move bolt_hand by x 60 y 20 mm speed 5 mm/s\nmain t\n",
              "m.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column, d.message) == (3, 30, "unexpected '20'")
    assert "'y' was read as the unit of 60" in d.note and "'by x 60 mm, y 20 mm'" in d.note


def test_a_name_spelt_like_a_rule_keyword_is_explained() -> None:
    text = ("output M: translate(bolt_hand, z) in mm\n    singletons Back = -0.1 mm, Is = 0 mm\n"
            "controller C: M from E\n    IF E IS Neg THEN M Is\n    IF E IS Pos THEN M Back\n")
    with pytest.raises(SkillErrors) as info:
        parse(text, "k.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.message) == (5, "unexpected 'E'")
    assert "'IF' was read as a name of the line before, which ends with 'Is'" in d.note
    # a rule that lacks a term is its own mistake, not a name of the line before
    with pytest.raises(SkillErrors) as info:
        parse(text.replace("THEN M Is", "THEN M Back").replace("IS Pos THEN", "IS THEN"),
              "k.skill")
    assert "line before" not in info.value.diagnostics[0].note


@pytest.mark.parametrize("after", ["        fail after 10 s as late\n",
                                   "    hold bolt_hand for 1 s\n"])
def test_an_and_with_no_condition_after_it_points_at_the_and(after: str) -> None:
    text = ("skill g\ntask t\n    wait for 1 s\n        until force(bolt_hand, z) < -1 N and"
            f"  # the rest forgotten\n{after}main t\n")
    with pytest.raises(SkillErrors) as info:
        parse(text, "g.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column, d.message) == (4, 42, "the condition after 'and' is missing")
    assert "line before" not in (d.note or "")


def test_or_in_a_guard_points_to_two_guards() -> None:
    text = ("skill g\ntask t\n    wait for 1 s\n"
            "        until force(bolt_hand, z) < -1 N or force(bolt_hand, x) > 2 N\nmain t\n")
    with pytest.raises(SkillErrors) as info:
        parse(text, "g.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column, d.message) == (4, 42, "unexpected 'or'")
    assert "a guard has no 'or'" in d.note and "rule" not in d.note


def test_a_file_with_old_mac_line_endings_has_its_lines() -> None:
    """Lines that end in a lone CR (classic Mac OS) are lines: without that the first comment
    ran to the end of the file (`the skill has no task`), and every error was at line 1 with
    the whole file shown as its source line."""
    from skilllang.compile import compile_source

    text = "# header\nskill m\ntask t\n    wait for 1 mm\nmain t\n".replace("\n", "\r")
    file = parse(text, "mac.skill")
    assert [(c.line, c.text) for c in file.comments] == [(1, "# header")]
    task = next(it for it in file.items if isinstance(it, ast.TaskDecl))
    assert task.name.span.line == 3
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "mac.skill")
    lines = info.value.render().splitlines()
    assert lines[0].startswith("mac.skill:4:16: wait duration: mm is a length")
    assert lines[1] == "        wait for 1 mm"


def test_a_word_in_a_comment_is_not_taken_for_the_word_before_a_mistake() -> None:
    """The hedge hint (and the others) look at the word before the unexpected token: a comment
    between them is not code (here 'very' ends a comment, and the mistake is the second Down)."""
    text = ("output M: translate(bolt_hand, z) in mm singletons Down = -1 mm\n"
            "controller C: M from E\n    IF E IS Neg THEN M Down  # pushes very\n"
            "        Down\n")
    with pytest.raises(SkillErrors) as info:
        parse(text, "c.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column, d.message) == (4, 9, "unexpected 'Down'")
    assert "hedges" not in d.note


RULES = """\
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm
controller ZCtl: MoveZ from FzErr
    IF FzErr IS Neg THEN MoveZ Down
    IF FzErr IS Pos THEN MoveZ Up
    learn rule a rate 0.01 mm/N
task t
    hold bolt_hand for 1 s using ZCtl
"""


@pytest.mark.parametrize(("old", "new", "message"), [
    ("THEN MoveZ Down", "THEN MoveZ", "the rule has no singleton after 'THEN MoveZ'"),
    ("THEN MoveZ Up", "THEN MoveZ", "the rule has no singleton after 'THEN MoveZ'"),
    ("THEN MoveZ Down", "THEN Down", "the rule has no output after THEN: write 'THEN MoveZ Down'"),
    ("THEN MoveZ Down", "THEN", "the rule ends at THEN: write its output and singleton after it"),
    ("THEN MoveZ Down", "THEN MoveZ IS", "the rule has no singleton after 'THEN MoveZ'"),
])
def test_a_rule_short_of_a_name_is_reported_at_its_then(old: str, new: str, message: str) -> None:
    """Without its singleton (or output) a rule takes the next line's first word for it (IF,
    learn) and the parser trips on the word after: a line that is fine."""
    text = RULES.replace(old, new)
    with pytest.raises(SkillErrors) as info:
        parse(text, "r.skill")
    d = info.value.diagnostics[0]
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().endswith(new))
    assert (d.line, d.column, d.message) == (line, 21, message), d  # at its THEN
    word = text.splitlines()[line].split()[0]
    assert f"'{word}' on line {line + 1} was read as part of it" in d.note


@pytest.mark.parametrize(("old", "new", "word"), [
    ("Up = 0.1 mm\n", "Up = 0.1 mm,\n", "controller"),
    ("MoveZ from FzErr\n", "MoveZ from FzErr,\n", "IF"),
    ("using ZCtl\n", "using ZCtl,  # and?\n\n", "until"),
])
def test_a_list_that_ends_in_a_comma_is_reported_at_the_comma(old: str, new: str,
                                                              word: str) -> None:
    """`using A,` at the end of a line takes the next line's keyword for the next item; the
    parser tripped on the word after that, with a list of what it expected that included the
    keyword it had just swallowed."""
    text = RULES.replace(old, new)
    if word == "until":
        text += "        until force(bolt_hand, z) < -1 N\n"
    with pytest.raises(SkillErrors) as info:
        parse(text, "l.skill")
    d = info.value.diagnostics[0]
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "," in ln and
                ln.split("#")[0].rstrip().endswith(","))
    column = text.splitlines()[line - 1].split("#")[0].rstrip().rindex(",") + 1
    assert (d.line, d.column, d.message) == (line, column, "the item after ',' is missing"), d
    assert f"'{word}' on line" in d.note and "was read as that item" in d.note


def test_a_name_with_a_letter_outside_ascii_is_explained() -> None:
    message = syntax_error("input Förce: force(bolt_hand, z) in [-1 N, 1 N]\n")
    first, _, _, note = message.splitlines()
    assert first == "bad.skill:1:8: unexpected character 'ö'"
    assert note.strip() == "names and units are ASCII (letters, digits, '_'): 'ö' cannot be in one"
    assert "cannot be in one" in syntax_error("task t\n    approach bolt_hand speed 5 µm/s\n")
    # not for a character that cannot be part of a word anyway
    assert "ASCII" not in syntax_error("skill x $")


@pytest.mark.parametrize(("old", "new", "at", "message", "word"), [
    ("task t\n", "task\n", (7, 1), "a name is missing after 'task'", "hold"),
    ("MoveZ from FzErr\n", "MoveZ from\n", (3, 24), "a name is missing after 'from'", "IF"),
    ("using ZCtl\n", "using\n", (8, 28), "a name is missing after 'using'", "fail"),
    (") in mm\n", ") in\n", (1, 39), "a unit is missing after 'in'", "singletons"),
])
def test_a_line_short_of_its_name_is_reported_where_it_ends(
        old: str, new: str, at: tuple[int, int], message: str, word: str) -> None:
    """`task` (or `from`, `using`, `in`) with nothing after it takes the keyword that starts
    the next line for its name; the parser tripped on the word after that keyword, a line
    that is fine, and listed what it expected there."""
    text = RULES.replace(old, new) + "        fail after 10 s\n"
    with pytest.raises(SkillErrors) as info:
        parse(text, "n.skill")
    d = info.value.diagnostics[0]
    assert ((d.line, d.column), d.message) == (at, message), d
    assert d.note == f"'{word}' on line {at[0] + 1} was read as that {message.split()[1]}"


def test_a_keyword_that_is_read_as_itself_is_not_taken_for_a_missing_name() -> None:
    """`wait` may have an arm, but `until` after it is the guard: the mistake is elsewhere."""
    with pytest.raises(SkillErrors) as info:
        parse("task t\n    wait\n        until 5\n", "w.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column, d.message) == (3, 15, "unexpected '5'"), d


@pytest.mark.parametrize(("text", "at", "message", "word"), [
    ("input X: force(bolt_hand, z) in [-1 N, 1 N\n    granularity 3\n", (1, 43), "']'",
     "granularity"),
    ("output M: translate(bolt_hand, z)\n    singletons A = 0 mm\n", (1, 34), "'in'",
     "singletons"),
    ("controller C: M\n    IF E IS A THEN M B\n", (1, 16), "'from'", "IF"),
    ("task t\n    hold bolt_hand\n        fail after\n    wait for 1 s\n", (3, 19), "a number",
     "wait"),
    ("task t\n    hold bolt_hand\n        until force(bolt_hand, z\n        fail after 1 s\n",
     (3, 33), "')' or ','", "fail"),
    ("curriculum\n    stage s\n        task t\n", (2, 12), "':'", "task"),
])
def test_a_line_short_of_its_last_piece_is_reported_where_it_ends(
        text: str, at: tuple[int, int], message: str, word: str) -> None:
    """The parser trips on the next line's first word, which is fine: the caret goes where
    the line before stops, after its last character."""
    with pytest.raises(SkillErrors) as info:
        parse(text, "e.skill")
    d = info.value.diagnostics[0]
    assert ((d.line, d.column), d.message) == (at, f"{message} is missing at the end of this "
                                                   "line"), d
    assert d.note == (f"the line ends there, and '{word}' on line {at[0] + 1} cannot continue "
                      "it")


def test_a_misspelt_keyword_that_starts_a_line_is_still_reported_at_itself() -> None:
    """When the line before may be complete, the word that starts the next line is the
    mistake (`untill` after a whole subtask), not the end of the line before."""
    with pytest.raises(SkillErrors) as info:
        parse("task t\n    hold bolt_hand for 1 s\n        untill time > 1 s\n", "u.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column) == (3, 9) and d.message.startswith("unexpected 'untill'"), d


@pytest.mark.parametrize(("text", "note"), [
    ("input X: force(bolt_hand, z) in [-1, 1] N granularity 2\n",
     "each end of the universe takes its unit inside the brackets: '[-1 N, 1 N]'"),
    ("curriculum\n    stage s: task t repeat 3 s\n",
     "'repeat' takes a plain count, without a unit"),
    ("input X: force(bolt_hand, z) in [-1 N, 1 N] granularity 3 mm\n",
     "'granularity' takes a plain count, without a unit"),
    (RULES.replace("THEN MoveZ Up", "THEN MoveZ 0.1 mm"),
     "a rule names one of MoveZ's singletons, not a value: declare it after 'singletons' "
     "(e.g. 'Stay = 0 mm')"),
    (RULES.replace("rate 0.01 mm/N\n", "rate 0.01 mm/N\n    learn rule b rate 0.01 mm/N\n"),
     "a controller has one learn clause: give all its options there"),
    ("input X: force(bolt_hand, z) in [\u221210 N, 10 N]\n",
     "'\u2212' (U+2212) is not ASCII: write '-'"),
    ("input X: torque(bolt_hand, z) in [-1 N\u00b7m, 1 N*m]\n",
     "'\u00b7' (U+00B7) is not ASCII: write '*'"),
    ("input X: force(bolt_hand, z) in [-1 N, 1 N] granularity 2\n    terms Neg Pos\n",
     "expected ',' before 'Pos': the items of a list are separated by commas"),
    ("input X: force(bolt_hand, z) in [-1 N, 1 N]\n    knots -1 N 0 N, 1 N\n",
     "expected ',' before '0': the items of a list are separated by commas"),
    (RULES.replace("task t\n", "task t:\n"),
     "'task' takes no ':' (only input, output, controller and stage have one): remove it"),
    ("curriculum:\n    stage s: task t\n",
     "'curriculum' takes no ':' (only input, output, controller and stage have one): remove it"),
    (RULES.replace("using ZCtl", "using ZCtl XCtl"),
     "expected ',' before 'XCtl': the items of a list are separated by commas"),
])
def test_a_value_or_character_where_the_grammar_has_none_is_explained(text: str,
                                                                       note: str) -> None:
    with pytest.raises(SkillErrors) as info:
        parse(text, "v.skill")
    assert info.value.diagnostics[0].note == note, info.value.diagnostics[0]


def test_a_misspelt_keyword_after_a_count_is_not_taken_for_a_unit() -> None:
    with pytest.raises(SkillErrors) as info:
        parse("curriculum\n    stage s: task t repeat 3 untill settled\n", "c.skill")
    d = info.value.diagnostics[0]
    assert "did you mean 'until'" in d.message and "count" not in d.note, d
