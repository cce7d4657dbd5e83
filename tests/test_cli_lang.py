"""`skilllang check`, `show`, `fmt` on directories and `--version`, in-process via main()."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from skilllang.cli import main

REPO = Path(__file__).resolve().parents[1]
SKILLS = sorted(str(p) for p in (REPO / "skills").glob("*.skill"))


def test_check_all_examples_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", *SKILLS]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok (") == len(SKILLS)


def test_check_reports_errors_and_exits_1(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.skill"
    bad.write_text("task t\n    approach bolt_hand speed 5 N until time > 1 s\n    wait for 1 mm\n")
    assert main(["check", SKILLS[0], str(bad)]) == 1
    err = capsys.readouterr().err.splitlines()
    heads = [line for line in err if not line.startswith(" ")]
    assert len(heads) == 2
    assert heads[0].startswith(f"{bad}:2:32: approach speed: N is a force")  # at the unit
    assert heads[1].startswith(f"{bad}:3:16: wait duration: mm is a length")


def test_unreadable_file_is_an_error_of_that_file(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "missing.skill"
    assert main(["check", str(missing)]) == 1
    first = capsys.readouterr().err.splitlines()[0]
    assert re.match(rf"^{re.escape(str(missing))}:1:1: cannot read the file", first)
    assert main(["check", str(tmp_path)]) == 2  # a directory with no skill in it
    assert "no .skill files below this directory" in capsys.readouterr().err


def test_a_directory_stands_for_the_skill_files_below_it(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "sub").mkdir()
    good = tmp_path / "good.skill"
    good.write_text(Path(SKILLS[0]).read_text())
    bad = tmp_path / "sub" / "bad.skill"
    bad.write_text("task t\n    wait for 1 mm\n")
    (tmp_path / "notes.txt").write_text("not a skill")
    assert main(["check", str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert f"{good}: ok (" in captured.out
    assert f"{bad}:2:16: wait duration: mm is a length" in captured.err
    assert "notes.txt" not in captured.out + captured.err
    (tmp_path / "other").mkdir()
    ugly = tmp_path / "other" / "ugly.skill"
    ugly.write_text("task   t\n    wait for 1 s\n")
    assert main(["fmt", "--check", str(tmp_path / "other")]) == 1  # fmt expands it too
    captured = capsys.readouterr()
    assert str(ugly) in captured.out + captured.err


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert re.fullmatch(r"skilllang \d+\.\d+\.\d+\n", capsys.readouterr().out)


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check"]) == 2
    assert main(["check", "--no-such-flag", SKILLS[0]]) == 2
    assert main(["export", SKILLS[0]]) == 2  # --vertices is required
    assert "usage:" in capsys.readouterr().err
    # an unknown flag is reported with the usage of the command it was given to
    assert main(["check", "--bogus", SKILLS[0]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: skilllang check") and "unrecognized arguments: --bogus" in err


def test_show_gives_the_learning_clause_in_the_skill_units(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", str(REPO / "skills" / "transport.skill")]) == 0
    out = capsys.readouterr().out
    # rule b: gamma as written (N/mm^3), no options of rule c
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("learning: rule b"))
    assert "gamma 0.2 N/mm^3" in line and "min 0.005 mm/N" in line
    assert "oscillation" not in line and "window" not in line


SHOWN = """\
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N]
    knots -10 N, -4 N, -1.5 N, -0.5 N, 0.5 N, 1.5 N, 4 N, 10 N
    terms HighNeg, MedNeg, LowNeg, Zero, LowPos, MedPos, HighPos
output MoveZ: translate(bolt_hand, z) in mm
    singletons VeryHighNeg = -0.2 mm, HighNeg = -0.1 mm, Stay = 0 mm
controller ZCtl: MoveZ from FzErr
    IF FzErr IS HighNeg THEN MoveZ VeryHighNeg
    IF FzErr IS MedNeg THEN MoveZ HighNeg
    learn rule a rate 0.01 mm/N
task screw
    approach bolt_hand speed 5 mm/s using ZCtl
    terminate on impulse torque(bolt_hand, z) < -0.3 N*m within 0.1 s as seated
"""



@pytest.mark.parametrize("clause, shown", [
    ("learn rule c rate 0.01 mm/N", "oscillation rate 0.02 mm/N, window 2"),  # the defaults
    ("learn rule c rate 0.01 mm/N oscillation rate 0 mm/N window 3",
     "oscillation rate 0 mm/N, window 3"),
])
def test_show_gives_rule_c_as_the_learner_runs_it(clause, shown, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.skill"
    path.write_text(SHOWN.replace("learn rule a rate 0.01 mm/N", clause))
    assert main(["show", str(path)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.strip().startswith("learning: rule c"))
    assert shown in line, line


def test_leak_and_dead_zone_are_shown_kept_by_fmt_and_checked_where_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`learn rule c ... leak 0.02 deadzone 0.5 N`: `show` prints both, `fmt` keeps them (its
    output is canonical and compiles to the same rule), and `check` points at a bad value."""
    path = tmp_path / "leak.skill"
    path.write_text(SHOWN.replace("learn rule a rate 0.01 mm/N",
                                  "learn rule c rate 0.01 mm/N leak 0.02 per 2 N deadzone 0.5 N"))
    assert main(["show", str(path)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.strip().startswith("learning: rule c"))
    assert line.endswith("sign +, leak 0.02 per 2 N, deadzone 0.5 N"), line
    assert main(["fmt", str(path)]) == 0
    assert "leak 0.02 per 2 N deadzone 0.5 N" in path.read_text()
    assert main(["fmt", "--check", str(path)]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.skill"
    bad.write_text(SHOWN.replace("learn rule a rate 0.01 mm/N",
                                 "learn rule c rate 0.01 mm/N leak 2 deadzone 0.5 mm"))
    assert main(["check", str(bad)]) == 1
    heads = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith(" ")]
    assert heads[0].startswith(f"{bad}:9:38: learning leak must be a fraction between 0 and 1")
    assert heads[1].startswith(f"{bad}:9:53: learning dead zone: mm is a length")


def test_show_prints_terms_intervals_rule_table_and_vertices(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    skill = tmp_path / "shown.skill"
    skill.write_text(SHOWN)
    assert main(["show", str(skill)]) == 0
    out = capsys.readouterr().out
    assert "controller ZCtl" in out and "rate 0.01 mm/N" in out
    # terms with their knot intervals in source units; the virtual end terms are marked
    assert re.search(r"0 <lo>\s+\(-18\.5, -4\) N\s+virtual", out)
    assert re.search(r"4 Zero\s+\(-1\.5, 1\.5\) N\s+core", out)
    # rule table: written rules, generated marginal ones with the core rule they copy
    assert re.search(r"HighNeg\s+-0\.2 mm \(VeryHighNeg\)\s+rule", out)
    assert re.search(r"<lo>\s+-0\.2 mm \(VeryHighNeg\)\s+marginal <- HighNeg", out)
    assert re.search(r"Zero\s+0 mm \(Stay\)\s+core", out)
    assert "task screw: approach; terminate on seated" in out


def test_show_covers_every_example(capsys: pytest.CaptureFixture[str]) -> None:
    for path in SKILLS:
        assert main(["show", path]) == 0
        assert "rule table = initial vertices" in capsys.readouterr().out


def test_show_marks_uncovered_core_combinations(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    skill = tmp_path / "s.skill"
    skill.write_text(
        "input E: force_error(bolt_hand, z) in [-1 N, 1 N] granularity 3 terms N, Z, P\n"
        "output M: translate(bolt_hand, z) in mm singletons Up = 0.1 mm\n"
        "controller C: M from E\n    IF E IS P THEN M Up\n"
        "task t\n    hold bolt_hand for 1 s using C\n")
    assert main(["show", str(skill)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"\n    N\s+0 mm\s+core\n", out)
    assert re.search(r"\n    P\s+0\.1 mm \(Up\)\s+rule\n", out)
    assert re.search(r"\n    <hi>\s+0\.1 mm \(Up\)\s+marginal <- P\n", out)


def test_show_of_a_bad_file_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.skill"
    bad.write_bytes(b"skill \xff\n")
    assert main(["show", str(bad)]) == 1
    assert "not UTF-8" in capsys.readouterr().err


def test_the_documented_examples_hold(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = (REPO / "docs" / "language.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```\n(.*?)```", doc, re.S)
    whole = next(b for b in blocks if b.startswith("skill press"))
    skill = tmp_path / "press.skill"
    skill.write_text(whole)
    assert main(["check", str(skill)]) == 0
    bad = tmp_path / "bad.skill"
    bad.write_text("skill bad\ninput Dist: distance(bolt_hand) in [300 mm, 500 mm] granularity 3\n"
                   "    terms Near, Far\ntask t\n"
                   "    approach bolt_hand speed 3 N until force(bolt_hand, z) < -2 N\n")
    capsys.readouterr()
    assert main(["check", str(bad)]) == 1
    shown = capsys.readouterr().err.replace(str(bad), "bad.skill")
    documented = next(b for b in blocks if b.startswith("$ skilllang check bad.skill"))
    assert shown == documented.split("\n", 1)[1]


def test_show_one_controller(capsys: pytest.CaptureFixture[str]) -> None:
    screw = str(REPO / "skills" / "screw.skill")
    assert main(["show", screw, "--controller", "RCtl"]) == 0
    out = capsys.readouterr().out
    assert "controller RCtl" in out and "controller ZCtl" not in out
    assert re.search(r"rate [0-9.e+-]+ deg/\(N\*m\)", out)  # in source units
    assert main(["show", screw, "-c", "NoSuchCtl"]) == 2
    assert "no controller 'NoSuchCtl'" in capsys.readouterr().err


def test_ctrl_c_in_a_language_command_exits_130_without_a_traceback(monkeypatch, capsys):
    from skilllang.cli import lang_commands

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lang_commands, "compile_file", interrupted)
    assert main(["check", SKILLS[0]]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err


def test_a_utf16_file_is_named_as_such_not_echoed_with_nul_bytes(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """UTF-16 text is mostly valid UTF-8 (ASCII with NUL bytes between): say what it is."""
    for name, data in (("bom.skill", "skill x\n".encode("utf-16")),
                       ("plain.skill", "skill x\n".encode("utf-16-le"))):
        path = tmp_path / name
        path.write_bytes(data)
        assert main(["check", str(path)]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"{path}:1:") and "NUL bytes; UTF-16?" in err, err
        assert "\x00" not in err and "save it as UTF-8" in err


UGLY = "task   t\n    wait for 1 s\n"  # not canonical: fmt rewrites it


def test_fmt_keeps_the_files_permissions(tmp_path: Path) -> None:
    """The rewrite is a new file renamed over the old one; it must not come out private (0600,
    what a temp file gets) or lose the bits the file had."""
    shared = tmp_path / "shared.skill"
    shared.write_text(UGLY)
    shared.chmod(0o664)
    assert main(["fmt", str(shared)]) == 0
    assert shared.read_text() == "task t\n    wait for 1 s\n"
    assert shared.stat().st_mode & 0o777 == 0o664


def test_export_writes_a_new_file_with_the_umasks_permissions(tmp_path: Path) -> None:
    from skilllang.cli.lang_commands import write_atomic

    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # what open() makes under this process's umask
    new = tmp_path / "new.skill"
    write_atomic(new, "task t\n    wait for 1 s\n")
    assert new.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777


def test_fmt_of_a_symlink_formats_the_file_it_names(tmp_path: Path) -> None:
    target = tmp_path / "real.skill"
    target.write_text(UGLY)
    link = tmp_path / "link.skill"
    link.symlink_to(target.name)
    assert main(["fmt", str(link)]) == 0
    assert link.is_symlink()  # not replaced by a copy, leaving the real file unformatted
    assert target.read_text() == "task t\n    wait for 1 s\n"


def test_an_output_that_is_not_a_regular_file_is_written_in_place(tmp_path: Path) -> None:
    """`export -o /dev/stdout` or a pipe: renaming over it would replace the device (as root,
    `-o /dev/null` would leave a regular file where /dev/null was)."""
    import os
    import threading

    from skilllang.cli.lang_commands import write_atomic

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    write_atomic(fifo, "task t\n")
    reader.join(timeout=10)
    assert got == ["task t\n"]
    assert fifo.is_fifo()


def test_check_reports_a_scenario_no_robots_scenarios_file_has(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`scenario grnd` compiled, and `check` said ok; `run` then refused it as a usage error
    with no position in the file."""
    skill = tmp_path / "typo.skill"
    skill.write_text("skill typo\nscenario grnd\ntask t\n    wait for 1 s\n")
    assert main(["check", str(skill)]) == 1
    captured = capsys.readouterr()
    assert ": ok" not in captured.out
    lines = captured.err.splitlines()
    assert lines[:3] == [f"{skill}:2:10: unknown scenario 'grnd' (did you mean 'grind'?)",
                         "    scenario grnd", "             ^"]
    assert "default" in lines[3] and "robots/scenarios" in lines[3]
    skill.write_text("skill typo\nscenario grind\ntask t\n    wait for 1 s\n")
    assert main(["check", str(skill)]) == 0


def test_check_reports_an_unknown_scenario_with_the_files_other_errors(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    skill = tmp_path / "typo.skill"
    skill.write_text("skill typo\nscenario grnd\ntask t\n    wait for 1 mm\n")
    assert main(["check", str(skill)]) == 1
    heads = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith(" ")]
    assert heads == [f"{skill}:2:10: unknown scenario 'grnd' (did you mean 'grind'?)",
                     f"{skill}:4:16: wait duration: mm is a length (mm), expected a time (s)"]


def test_a_closed_stdout_stops_check_quietly_with_141() -> None:
    """`skilllang check skills | head -1`: the reader goes away; check printed a Python
    traceback (BrokenPipeError). Here stdout is a pipe whose reader is closed from the start."""
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run([sys.executable, "-m", "skilllang.cli", "check", "skills"],
                              stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == ""  # no traceback, no "Exception ignored" at exit


def test_fmt_and_export_leave_a_read_only_file_as_it_is(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The rewrite renames a new file over the old one, which the directory allows whatever the
    file's mode: a file made read-only (chmod a-w) was rewritten, its mode kept, and `fmt`
    said `formatted`."""
    from skilllang.cli.lang_commands import write_atomic

    locked = tmp_path / "locked.skill"
    locked.write_text(UGLY)
    locked.chmod(0o444)
    assert main(["fmt", str(locked)]) == 1
    captured = capsys.readouterr()
    assert captured.err.strip() == f"{locked}:1:1: cannot write the file: the file is read-only"
    assert "formatted" not in captured.out
    assert locked.read_text() == UGLY and locked.stat().st_mode & 0o777 == 0o444
    assert main(["fmt", "--check", str(locked)]) == 1  # --check only reads it
    with pytest.raises(PermissionError):
        write_atomic(locked, "task t\n    wait for 1 s\n")  # export -o goes through this
    assert locked.read_text() == UGLY
    assert [p.name for p in tmp_path.iterdir()] == ["locked.skill"]  # no temp file left


@pytest.mark.parametrize("module", ["skilllang", "skilllang.cli"])
def test_python_dash_m_runs_the_command(module: str) -> None:
    """`python -m skilllang` is the `skilllang` command too (it was "No module named
    skilllang.__main__")."""
    import subprocess

    done = subprocess.run([sys.executable, "-m", module, "check", "skills/screw.skill"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("skills/screw.skill: ok")


def test_check_reads_standard_input_for_a_dash(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """`check -` read a file named '-' (`-:1:1: cannot read the file`); an editor's buffer or
    a script's pipe is checked as linters check it, named <stdin>."""
    import io

    root = Path(__file__).resolve().parent.parent
    text = (root / "skills" / "screw.skill").read_bytes()
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text)))
    assert main(["check", "-"]) == 0
    assert capsys.readouterr().out.startswith("<stdin>: ok (5 controllers, ")
    bad = text.replace(b"force_error(bolt_hand, x)", b"force_error(bolt_hand, q)", 1)
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(bad)))
    assert main(["check", "-"]) == 1
    err = capsys.readouterr().err
    line = bad.decode().splitlines().index(next(ln for ln in bad.decode().splitlines()
                                                if "bolt_hand, q)" in ln)) + 1
    assert err.startswith(f"<stdin>:{line}:"), err
    assert "unknown axis 'q'" in err and "Traceback" not in err


def test_standard_input_named_twice_is_refused_before_anything_is_read(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """`check - -` checked the buffer, then an empty second read: `<stdin>:1:1: the skill has
    no task`, exit 1, for a file that was fine."""
    import io

    text = (REPO / "skills" / "screw.skill").read_bytes()
    stdin = io.TextIOWrapper(io.BytesIO(text))
    monkeypatch.setattr(sys, "stdin", stdin)
    for command in ("check", "fmt"):
        assert main([command, "-", SKILLS[0], "-"]) == 2
        out, err = capsys.readouterr()
        assert out == ""
        assert err == ("skilllang: - (standard input) is named 2 times; it can be read only "
                       "once: name it once\n")
    assert stdin.buffer.tell() == 0  # nothing was read
    assert main(["check", "-"]) == 0


def test_show_and_fmt_read_standard_input_for_a_dash(monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """They read a file named '-' (`-:1:1: cannot read the file`), as check did once; fmt
    writes the formatted text to stdout, as gofmt and black do with standard input."""
    import io

    path = REPO / "skills" / "screw.skill"
    text = path.read_text()

    def stdin(data: str) -> None:
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data.encode())))

    stdin(text)
    assert main(["show", "-"]) == 0
    shown = capsys.readouterr().out
    assert main(["show", str(path)]) == 0
    assert shown == capsys.readouterr().out.replace(f"({path})", "(<stdin>)", 1)
    untidy = text.replace("\n    IF ", "\n  IF ")
    assert untidy != text
    stdin(untidy)
    assert main(["fmt", "-"]) == 0
    assert capsys.readouterr().out == text
    stdin(untidy)
    assert main(["fmt", "--check", "-"]) == 1
    assert capsys.readouterr().out == ("<stdin>: not in canonical layout (skilllang fmt - "
                                       "prints it so)\n")
    stdin(text)
    assert main(["fmt", "--check", "-"]) == 0
    assert capsys.readouterr().out == ""
    stdin("skill x\ntask t\n    wait for\n")
    assert main(["fmt", "-"]) == 1  # nothing on stdout: an editor keeps its buffer
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("<stdin>:3:")


def documented_synopses() -> dict[str, str]:
    """command -> its synopsis in docs/running.md's and docs/language.md's command blocks,
    continuation lines joined, comments dropped."""
    found: dict[str, str] = {}
    running = (REPO / "docs" / "running.md").read_text().split("\n\n")[1]  # the first block
    language = (REPO / "docs" / "language.md").read_text().split("```\n")[1]
    for block in (running, language):
        entry = ""
        for line in block.splitlines() + ["skilllang end"]:
            text = line.split("#", 1)[0].strip()
            if text.startswith("skilllang "):
                if entry.split()[1:2]:
                    found[entry.split()[1]] = entry
                entry = text
            elif text:
                entry += " " + text
    return found


def test_every_commands_help_and_documented_synopsis_agree() -> None:
    """The docs' synopses and `--help` name the same options and the same positionals
    (`run --help` said `skill`, `inspect --help` `recording`, the docs SKILL and RUN.rrd;
    export's `--vertices FILE` was `LEARNED.json` in the docs, run's `--load VERTICES`)."""
    import argparse

    from skilllang.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    docs = documented_synopses()
    assert set(docs) == set(commands.choices) | {"--version"}
    for name, sub in commands.choices.items():
        words = set(re.split(r"[\s\[\]]+", docs[name].replace("...", " ")))
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if action.option_strings:
                assert words & set(action.option_strings), (name, action.option_strings)
            else:  # a positional: the docs' word for it, in the usage line too
                assert action.metavar in words, (name, action.metavar, docs[name])
        options = {w for w in words if w.startswith("-")}
        known = {o for a in sub._actions for o in a.option_strings}
        assert options <= known, (name, options - known)


def test_an_empty_file_is_called_empty(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """`touch x.skill` (or a redirect that wrote nothing) read `the skill has no task`, as if
    a skill were there without one."""
    empty = tmp_path / "empty.skill"
    empty.write_text(" \n\n")
    assert main(["check", str(empty)]) == 1
    assert capsys.readouterr().err.splitlines()[0] == f"{empty}:1:1: the file is empty"
    comments = tmp_path / "comments.skill"
    comments.write_text("# a skill to come\n")
    assert main(["check", str(comments)]) == 1
    assert capsys.readouterr().err.splitlines()[0] == f"{comments}:1:1: the skill has no task"


def test_a_mistyped_command_gets_a_guess(capsys: pytest.CaptureFixture[str]) -> None:
    """argparse said `invalid choice: 'chek' (choose from 'check', 'show', ...)`, no guess."""
    assert main(["chek", "skills"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: skilllang")
    assert err.splitlines()[-1] == ("skilllang: error: unknown command 'chek' (did you mean "
                                    "'check'?); the commands: check, show, fmt, export, run, "
                                    "compare, sweep, inspect, scenarios")
    assert main(["xyz"]) == 2
    assert "unknown command 'xyz'; the commands: check," in capsys.readouterr().err
    assert main(["--version"]) == 0  # options before a command are argparse's still


def test_an_option_before_its_command_is_named_as_such(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """`skilllang --json run x` said `skilllang run: error: unrecognized arguments: --json`,
    as if run had no --json."""
    assert main(["--json", "run", "x.skill"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        "skilllang: error: --json is an option of the command: put it after 'run' "
        "(skilllang run ... --json)")
    assert main(["--strict", "check", SKILLS[0]]) == 2
    assert "--strict is an option of the command: put it after 'check'" in (
        capsys.readouterr().err)
    assert main(["--bogus", "check", SKILLS[0]]) == 2  # an option of no command: argparse's
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_help_is_a_command_too(capsys: pytest.CaptureFixture[str]) -> None:
    """`skilllang help run` (git's and pip's way) was `unknown command 'help'`."""
    assert main(["help"]) == 0
    assert capsys.readouterr().out.startswith("usage: skilllang [-h] [--version] COMMAND")
    assert main(["help", "run"]) == 0
    assert capsys.readouterr().out.startswith("usage: skilllang run ")
