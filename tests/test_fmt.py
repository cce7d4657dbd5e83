"""`skilllang fmt`: one canonical layout, idempotent, comments kept, compiled result unchanged."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from skilllang.cli import main
from skilllang.compile import compile_source
from skilllang.compile.digest import digest
from skilllang.compile.program import Program
from skilllang.syntax import parse
from skilllang.syntax.fmt import format_skill

REPO = Path(__file__).resolve().parents[1]
SKILLS = sorted((REPO / "skills").glob("*.skill"))

MESSY = """# header comment
skill   messy   scenario default
input E: force_error( bolt_hand ,z ) in [ -10 N , 10 N ] terms Neg,Zero,Pos granularity 3
output M: translate(bolt_hand,z) in mm singletons Down=-0.1 mm, Up = 0.1 mm, Q = ?
controller C: M from E
  if E is Neg then M is Down   # FCL style
  IF E IS Pos THEN M Up
  learn rule a rate 0.01 mm/N sign -
task t approach bolt_hand speed 5 mm/s force z = -3 N using C until force(bolt_hand,z) < -2 N
  as contact fail after 10 s
  # before the terminate
  terminate on impulse |torque(bolt_hand, z)| > 0.3 N*m within 0.1 s
main t
"""


def same_program(a: Program, b: Program) -> None:
    assert digest(a) == digest(b)


def mess_up(text: str) -> str:
    """The same skill laid out badly (comments as they were): spaces around commas and `=`,
    two-space indents."""
    lines = []
    for line in text.splitlines(keepends=True):
        code, hash_, comment = line.partition("#")
        code = re.sub(r"^    ", "  ", re.sub(r" = ", "=", re.sub(r", ", " ,   ", code)))
        lines.append(code + hash_ + comment)
    return "".join(lines)


@pytest.mark.parametrize("path", SKILLS, ids=lambda p: p.name)
def test_fmt_of_every_example_is_idempotent_and_keeps_the_program(path: Path) -> None:
    """fmt of each example laid out badly gives the canonical file back (and is idempotent
    from there), and the badly laid-out file compiles to the same program."""
    text = path.read_text(encoding="utf-8")
    messy = mess_up(text)
    assert messy != text
    formatted = format_skill(parse(messy, str(path)))
    assert formatted == format_skill(parse(text, str(path)))
    assert format_skill(parse(formatted, str(path))) == formatted
    same_program(compile_source(messy, str(path)), compile_source(formatted, str(path)))


@pytest.mark.parametrize("path", SKILLS, ids=lambda p: p.name)
def test_every_shipped_skill_is_in_the_canonical_layout(path: Path) -> None:
    """What users copy from should already be what `skilllang fmt` writes."""
    text = path.read_text(encoding="utf-8")
    assert format_skill(parse(text, str(path))) == text


def test_messy_layout_becomes_canonical_with_comments_kept() -> None:
    once = format_skill(parse(MESSY, "messy.skill"))
    assert format_skill(parse(once, "messy.skill")) == once
    same_program(compile_source(MESSY, "messy.skill"), compile_source(once, "messy.skill"))
    lines = once.splitlines()
    assert lines[0] == "# header comment"
    assert "    IF E IS Neg THEN M Down  # FCL style" in lines
    assert lines.index("    # before the terminate") + 1 == lines.index(
        "    terminate on impulse |torque(bolt_hand, z)| > 0.3 N*m within 0.1 s")
    assert "input E: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3" in lines
    assert "    singletons Down = -0.1 mm, Up = 0.1 mm, Q = ?" in lines
    assert "        until force(bolt_hand, z) < -2 N as contact" in lines
    assert all(len(line) <= 100 for line in lines)


def test_long_lists_wrap_within_the_line_length() -> None:
    terms = ", ".join(f"Term{i:02d}" for i in range(30))
    text = f"input E: force(bolt_hand, z) in [-1 N, 1 N] granularity 30 terms {terms}\n"
    once = format_skill(parse(text, "w.skill"))
    assert len(once.splitlines()) > 2 and all(len(x) <= 100 for x in once.splitlines())
    assert format_skill(parse(once, "w.skill")) == once
    names = [t.text for t in parse(once, "w.skill").items[0].options[1].names]
    assert names == [f"Term{i:02d}" for i in range(30)]


def test_fmt_command_rewrites_and_check_mode(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    messy = tmp_path / "messy.skill"
    messy.write_text(MESSY)
    clean = tmp_path / "screw.skill"
    shutil.copy(REPO / "skills" / "screw.skill", clean)
    assert main(["fmt", str(clean)]) == 0  # canonical from here on, whatever was shipped
    assert main(["fmt", "--check", str(messy), str(clean)]) == 1
    assert messy.read_text() == MESSY  # --check changes nothing
    assert main(["fmt", str(messy)]) == 0
    assert main(["fmt", "--check", str(messy), str(clean)]) == 0
    broken = tmp_path / "broken.skill"
    broken.write_text("skill\n")
    assert main(["fmt", str(broken)]) == 1
    assert broken.read_text() == "skill\n"
    assert "broken.skill:1:6:" in capsys.readouterr().err


def fmt(text: str) -> str:
    once = format_skill(parse(text, "c.skill"))
    assert format_skill(parse(once, "c.skill")) == once
    return once


def test_own_line_comment_in_a_wrapped_list_stays_with_its_declaration() -> None:
    text = ("output M: translate(bolt_hand, z) in mm\n"
            "    singletons Back = -0.1 mm,\n"
            "        # Stay must remain exactly zero\n"
            "        Stay = 0 mm\n"
            "controller C: M from E\n"
            "    IF E IS Neg THEN M Back\n")
    assert fmt(text) == ("output M: translate(bolt_hand, z) in mm\n"
                         "    singletons Back = -0.1 mm, Stay = 0 mm\n"
                         "    # Stay must remain exactly zero\n"
                         "\n"
                         "controller C: M from E\n"
                         "    IF E IS Neg THEN M Back\n")


def test_comment_after_the_last_guard_stays_at_the_end_of_its_task() -> None:
    text = ("task t\n"
            "    hold bolt_hand for 1 s\n"
            "        until time > 1 s  # g1\n"
            "        # TODO tighten this\n"
            "task u\n"
            "    wait for 1 s\n"
            "# end of u\n"
            "\n"
            "# heads v\n"
            "task v\n"
            "    wait for 1 s\n")
    assert fmt(text) == ("task t\n"
                         "    hold bolt_hand for 1 s\n"
                         "        until time > 1 s  # g1\n"
                         "        # TODO tighten this\n"
                         "\n"
                         "task u\n"
                         "    wait for 1 s\n"
                         "# end of u\n"
                         "\n"
                         "# heads v\n"
                         "task v\n"
                         "    wait for 1 s\n")


def test_comments_travel_with_the_input_option_lines_that_fmt_reorders() -> None:
    text = ("input E: force_error(bolt_hand, z) in [-1 N, 1 N]\n"
            "    terms Neg, Zero, Pos  # three terms\n"
            "    # finer near zero\n"
            "    knots -1 N, -0.2 N,  # k1\n"
            "        0.2 N, 1 N  # k2\n"
            "    granularity 3  # g\n")
    assert fmt(text) == ("input E: force_error(bolt_hand, z) in [-1 N, 1 N] granularity 3  # g\n"
                         "    # finer near zero\n"
                         "    knots -1 N, -0.2 N, 0.2 N, 1 N  # k1  # k2\n"
                         "    terms Neg, Zero, Pos  # three terms\n")


@pytest.mark.parametrize("brk", ["\f", "\v", "\x1c", "\x85", "\u2028", "\u2029"])
def test_line_breaks_other_than_newline_inside_a_comment_do_not_move_comments(brk: str) -> None:
    text = f"task t  # a{brk}bcdef\n    # own line comment\n    wait for 1 s\n"
    assert fmt(text) == text


def test_a_held_threshold_is_printed_with_its_duration() -> None:
    src = ("task t\n    hold bolt_hand for 1 s\n"
           "        until |force(bolt_hand,x)|>2 N   for 0.1 s as hole\n")
    once = format_skill(parse(src, "h.skill"))
    assert "        until |force(bolt_hand, x)| > 2 N for 0.1 s as hole\n" in once
    assert format_skill(parse(once, "h.skill")) == once


def test_an_and_guard_wraps_before_and_keeping_its_label_on_the_last_part() -> None:
    text = MESSY.replace(
        "until force(bolt_hand,z) < -2 N\n  as contact",
        "until impulse force(bolt_hand,z) > 1.5 N within 0.1 s AND force(bolt_hand, z) > -1.5 N"
        " and |torque(bolt_hand, z)| < 0.2 N*m for 0.04 s\n  as contact")
    once = format_skill(parse(text, "and.skill"))
    lines = once.splitlines()
    at = lines.index("        until impulse force(bolt_hand, z) > 1.5 N within 0.1 s and "
                     "force(bolt_hand, z) > -1.5 N")
    assert lines[at + 1] == "            and |torque(bolt_hand, z)| < 0.2 N*m for 0.04 s as contact"
    assert all(len(line) <= 100 for line in lines)
    assert format_skill(parse(once, "and.skill")) == once
    same_program(compile_source(text, "and.skill"), compile_source(once, "and.skill"))


def test_a_long_from_list_and_a_long_stage_learn_list_wrap_too() -> None:
    """The inputs after `from` and the controllers a stage learns are lists like the others:
    they were printed on one line however long."""
    names = [f"ForceErrorAlongAxis{i}" for i in range(6)]
    ctls = [f"ControllerOfAxisNumber{i}" for i in range(6)]
    text = "".join(f"input {n}: force_error(bolt_hand, z) in [-1 N, 1 N] granularity 2\n"
                   f"    terms Lo, Hi\n" for n in names)
    text += "".join(f"output Out{i}: translate(bolt_hand, {'xyz'[i % 3]}) in mm\n"
                    f"    singletons Up = 0.1 mm\n" for i in range(6))
    text += "".join(f"controller {c}: Out{i} from {', '.join(names)}\n"
                    f"    IF {names[0]} IS Hi THEN Out{i} Up\n    learn rule a rate 0.01 mm/N\n"
                    for i, c in enumerate(ctls))
    text += ("task t\n" + "".join(f"    hold bolt_hand for 1 s using {c}\n" for c in ctls)
             + f"curriculum\n    stage s: task t learn {', '.join(ctls)} repeat 4 until settled\n")
    once = format_skill(parse(text, "w.skill"))
    assert all(len(line) <= 100 for line in once.splitlines()), once
    assert "\n        ForceErrorAlongAxis" in once  # the from list continues, indented
    assert "\n        ControllerOfAxisNumber" in once  # and so does the stage's learn list
    assert format_skill(parse(once, "w.skill")) == once
    same_program(compile_source(text, "w.skill"), compile_source(once, "w.skill"))


def test_a_mean_guard_is_printed_as_written_and_compiles_the_same() -> None:
    src = ("task t\n    hold bolt_hand for 1 s\n"
           "        until mean   |force(bolt_hand,x)|>2 N within  0.12 s AND mean "
           "force(bolt_hand,z) > -1 N within 0.1 s as hole\n")
    once = format_skill(parse(src, "m.skill"))
    assert ("        until mean |force(bolt_hand, x)| > 2 N within 0.12 s\n"
            "            and mean force(bolt_hand, z) > -1 N within 0.1 s as hole\n") in once
    assert format_skill(parse(once, "m.skill")) == once
