"""Reusable step sequences (`steps NAME` ... `do NAME`): parse, inlining, phase names, the digest
of the written-out skill, every error (once, where it is written), fmt and show."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import pytest
from lark import Lark
from lark import logger as lark_logger

from skilllang.cli import main
from skilllang.compile import SkillErrors, compile_file, compile_source
from skilllang.compile.digest import digest
from skilllang.compile.program import Program
from skilllang.compile.show import show_program
from skilllang.syntax import ast, parse
from skilllang.syntax.fmt import format_skill
from skilllang.syntax.resources import data_path

REPO = Path(__file__).resolve().parents[1]

HEAD = """\
skill s

input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos

output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm

controller ZCtl: MoveZ from FzErr
    IF FzErr IS Neg THEN MoveZ Down
    IF FzErr IS Pos THEN MoveZ Up
    learn rule a rate 0.01 mm/N halve every 2 steps
"""
FIND_HOLE = """\
    move bolt_hand by x 2 mm speed 5 mm/s
    approach bolt_hand speed 5 mm/s
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s as no_contact
    spiral_search bolt_hand radius 3 mm pitch 0.5 mm speed 2 mm/s force z = -3 N using ZCtl
        until force(bolt_hand, z) > -1 N as in_hole
"""
NOTCH = """\
    notch_find bolt_hand speed 30 deg/s force z = -3 N using ZCtl
        until impulse force(bolt_hand, z) > 1.5 N within 0.1 s as notch
"""
WIGGLE = """\
    rotate bolt_hand by 20 deg speed 20 deg/s
    rotate bolt_hand by -20 deg speed 20 deg/s
"""
TAIL = """\
curriculum
    stage one: task practise learn ZCtl

main screw
"""
# `steps` right after a learn clause's `halve every 2 steps`: the one place the keyword is shared
STEPS = (HEAD + "\nsteps find_hole  # off the rendezvous, down, around\n" + FIND_HOLE
         + "\nsteps wiggle\n" + WIGGLE
         + "\ntask screw\n    do find_hole\n" + NOTCH + "    do wiggle\n    do wiggle\n"
         + "    terminate on after 60 s as seated\n"
         + "\ntask practise\n    do find_hole\n    hold bolt_hand for 1 s using ZCtl\n\n" + TAIL)
# the same skill with every `do` written out by hand
WRITTEN_OUT = (HEAD + "\ntask screw\n" + FIND_HOLE + NOTCH + WIGGLE + WIGGLE
               + "    terminate on after 60 s as seated\n"
               + "\ntask practise\n" + FIND_HOLE + "    hold bolt_hand for 1 s using ZCtl\n\n"
               + TAIL)
SCREW_NAMES = ["move", "approach", "spiral_search", "notch_find", "rotate", "rotate_2",
               "rotate_3", "rotate_4"]


def line_of(text: str, needle: str, nth: int = 1) -> int:
    """The 1-based line of the nth line containing `needle`."""
    found = [n for n, line in enumerate(text.splitlines(), start=1) if needle in line]
    assert len(found) >= nth, (needle, found)
    return found[nth - 1]


def diagnostics(text: str) -> list[tuple[int, int, str, str]]:
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    return [(d.line, d.column, d.message, d.note) for d in info.value.diagnostics]


def rendered(text: str) -> list[str]:
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    return info.value.render().splitlines()


def caret_under(lines: list[str], head: str, word: str) -> None:
    """The message `head` is followed by its source line and a caret under `word`."""
    at = next(k for k, line in enumerate(lines) if line.startswith(head))
    source, caret = lines[at + 1], lines[at + 2]
    assert source[caret.index("^"):].startswith(word), (source, caret)


def write_out(text: str) -> str:
    """An independent oracle: the skill with each `do NAME` line replaced by the lines of the
    steps block NAME (recursively) and the steps blocks removed, done on the text."""
    blocks: dict[str, list[str]] = {}
    kept: list[str] = []
    current: list[str] | None = None
    for line in text.splitlines():
        match = re.match(r"steps (\w+)", line)
        if match:
            current = blocks.setdefault(match.group(1), [])
        elif current is not None and (line.startswith(" ") or not line.strip()):
            current.append(line)
            continue
        else:
            current = None
        if current is None:
            kept.append(line)

    def expand(lines: list[str]) -> list[str]:
        out = []
        for line in lines:
            do = re.fullmatch(r"\s+do (\w+)\s*", line)
            out += expand(blocks[do.group(1)]) if do else [line]
        return out

    return "\n".join(expand(kept)) + "\n"


def phase_names(program: Program, task: str) -> list[str]:
    return [p.name for p in program.tasks[task].phases]


# ---- parse -----------------------------------------------------------------------------------


def test_steps_and_do_parse_with_their_positions() -> None:
    file = parse(STEPS, "s.skill")
    blocks = [it for it in file.items if isinstance(it, ast.StepsDecl)]
    assert [b.name.text for b in blocks] == ["find_hole", "wiggle"]
    find_hole = blocks[0]
    at = line_of(STEPS, "steps find_hole")
    assert (find_hole.name.span.line, find_hole.name.span.column) == (at, 7)
    assert [s.kind.text for s in find_hole.steps] == ["move", "approach", "spiral_search"]
    screw = next(it for it in file.items if isinstance(it, ast.TaskDecl))
    kinds = [type(s).__name__ for s in screw.steps]
    assert kinds == ["DoStep", "PhaseDecl", "DoStep", "DoStep", "Terminate"]
    do = screw.steps[0]
    assert isinstance(do, ast.DoStep) and do.name.text == "find_hole"
    assert (do.span.line, do.span.column) == (line_of(STEPS, "    do find_hole"), 5)
    assert (do.name.span.line, do.name.span.column) == (do.span.line, 8)


def test_a_do_may_follow_a_subtask_without_an_arm_and_name_a_keyword_like_block() -> None:
    text = "steps hold\n    wait for 1 s\ntask t\n    wait\n    do hold\n"
    task = parse(text, "k.skill").items[1]
    assert isinstance(task, ast.TaskDecl)
    assert [type(s).__name__ for s in task.steps] == ["PhaseDecl", "DoStep"]
    assert task.steps[1].name.text == "hold"  # type: ignore[union-attr]


def test_a_halving_without_its_steps_before_a_steps_block_is_explained() -> None:
    text = STEPS.replace("halve every 2 steps\n", "halve every 2\n")
    with pytest.raises(SkillErrors) as info:
        parse(text, "h.skill")
    d = info.value.diagnostics[0]
    assert (d.line, d.column) == (line_of(text, "steps find_hole"), 7)
    assert d.message == "unexpected 'find_hole'"
    assert "read as the end of 'halve every 2'" in d.note
    assert "write 'halve every 2 steps' in full" in d.note


def test_the_grammar_has_one_conflict_the_documented_one(caplog: pytest.LogCaptureFixture) -> None:
    """`halve every N` with its optional `steps` before a `steps` block: LALR shifts. Any other
    conflict would silently change how some file parses."""
    grammar = data_path("grammar/skill.lark").read_text(encoding="utf-8")
    lark_logger.addHandler(caplog.handler)
    try:
        with caplog.at_level(logging.DEBUG, logger=lark_logger.name):
            Lark(grammar, parser="lalr", debug=True)
    finally:
        lark_logger.removeHandler(caplog.handler)
    conflicts = {r.getMessage() for r in caplog.records if "conflict" in r.getMessage().lower()}
    assert conflicts == {"Shift/Reduce conflict for terminal STEPS: (resolving as shift)"}
    assert any("learn_opt : HALVE EVERY count" in r.getMessage() for r in caplog.records)


# ---- compile ---------------------------------------------------------------------------------


def test_do_inlines_the_phases_numbered_over_the_whole_task() -> None:
    program = compile_source(STEPS, "s.skill")
    assert phase_names(program, "screw") == SCREW_NAMES
    assert phase_names(program, "practise") == ["move", "approach", "spiral_search", "hold"]
    screw = program.tasks["screw"].phases
    approach = screw[1]
    assert approach.params == {"speed": pytest.approx(0.005)}
    assert [g.label for g in approach.guards] == ["contact", "no_contact"]
    # the phase points at where it is written, and knows the `do` that brought it
    assert approach.span is not None and approach.span.line == line_of(STEPS, "    approach ")
    assert [(v.steps, v.span.line) for v in approach.via] == [
        ("find_hole", line_of(STEPS, "    do find_hole"))]
    assert screw[3].via == ()  # notch_find is written in the task
    first, second = screw[4].via, screw[6].via  # the two `do wiggle`
    assert first != second and [v.steps for v in first + second] == ["wiggle", "wiggle"]
    assert [g.label for g in program.tasks["screw"].terminate] == ["seated"]


def test_inlining_gives_the_program_and_digest_of_the_skill_written_out() -> None:
    inlined = compile_source(STEPS, "s.skill")
    written = compile_source(WRITTEN_OUT, "s.skill")
    assert write_out(STEPS).count("do ") == 0
    assert digest(inlined) == digest(written)
    assert inlined.source_hash == written.source_hash
    assert inlined.source_hash == compile_source(write_out(STEPS), "s.skill").source_hash
    for name in inlined.tasks:
        assert [digest(p) for p in inlined.tasks[name].phases] == [
            digest(p) for p in written.tasks[name].phases]
    # the provenance is there, and out of the digest
    assert any(p.via for p in inlined.tasks["screw"].phases)
    assert not any(p.via for p in written.tasks["screw"].phases)
    assert "via" not in digest(inlined.tasks["screw"].phases[0])
    # and what the phases do is in it: changing one inlined phase changes the hash
    changed = compile_source(STEPS.replace("speed 5 mm/s\n", "speed 6 mm/s\n"), "s.skill")
    assert changed.source_hash != inlined.source_hash


def test_screw_skill_is_written_with_steps_and_compiles_as_written_out() -> None:
    """Its recorded digest is checked with the other shipped skills' (test_marginal_rules)."""
    path = REPO / "skills" / "screw.skill"
    text = path.read_text(encoding="utf-8")
    assert "steps find_hole" in text and text.count("do find_hole") >= 2
    program = compile_file(path)
    written = compile_source(write_out(text), str(path))
    assert "do " not in write_out(text)
    assert digest(program) == digest(written)
    assert program.source_hash == written.source_hash
    assert phase_names(program, "small_turns") == [
        "move", "approach", "spiral_search", "rotate", "rotate_2", "rotate_3", "rotate_4"]


def test_steps_nest_and_a_block_may_be_done_by_several_blocks() -> None:
    text = (HEAD + "\nsteps hole\n" + FIND_HOLE + "\nsteps notch\n    do hole\n" + NOTCH
            + "\nsteps both_ways\n    do wiggle\n    do notch\n    do wiggle\n"
            + "\nsteps wiggle\n" + WIGGLE
            + "\ntask screw\n    do both_ways\n    hold bolt_hand for 1 s\n")
    program = compile_source(text, "n.skill")
    assert phase_names(program, "screw") == ["rotate", "rotate_2", "move", "approach",
                                             "spiral_search", "notch_find", "rotate_3",
                                             "rotate_4", "hold"]
    via = [[v.steps for v in p.via] for p in program.tasks["screw"].phases]
    assert via == [["both_ways", "wiggle"]] * 2 + [["both_ways", "notch", "hole"]] * 3 + [
        ["both_ways", "notch"], ["both_ways", "wiggle"], ["both_ways", "wiggle"], []]
    flat = ("task screw\n" + WIGGLE + FIND_HOLE + NOTCH + WIGGLE + "    hold bolt_hand for 1 s\n")
    assert program.source_hash == compile_source(HEAD + flat, "n.skill").source_hash


def test_an_unused_steps_block_is_checked_and_changes_nothing() -> None:
    used = compile_source(WRITTEN_OUT, "s.skill")
    with_unused = WRITTEN_OUT.replace("\ncurriculum", "\nsteps spare\n    wait for 1 s\n"
                                      "\ncurriculum")
    assert compile_source(with_unused, "s.skill").source_hash == used.source_hash
    bad = with_unused.replace("wait for 1 s", "wait for 1 N")
    ((line, column, message, _),) = diagnostics(bad)
    assert (line, column) == (line_of(bad, "wait for 1 N"), 16)  # at the unit
    assert message == "wait duration: N is a force (N), expected a time (s)"


# ---- errors ----------------------------------------------------------------------------------


def test_an_error_in_a_steps_block_is_reported_once_where_it_is_written() -> None:
    # find_hole is done by two tasks: its wrong unit is one error, at its line in the block
    text = STEPS.replace("pitch 0.5 mm speed 2 mm/s", "pitch 0.5 mm speed 2 N")
    found = diagnostics(text)
    assert [(line, message) for line, _, message, _ in found] == [
        (line_of(text, "speed 2 N"), "spiral_search speed: N is a force (N), expected a speed "
         "(mm/s)")]
    lines = rendered(text)
    caret_under(lines, f"t.skill:{found[0][0]}:{found[0][1]}: spiral_search speed", "N")


def test_an_undefined_do_is_an_error_with_a_suggestion() -> None:
    text = STEPS.replace("    do wiggle\n    do wiggle", "    do wiggle\n    do wigle")
    at = line_of(text, "do wigle")
    assert diagnostics(text) == [(at, 8, "undefined steps block 'wigle' (did you mean "
                                  "'wiggle'?)", "")]
    caret_under(rendered(text), f"t.skill:{at}:8: undefined steps block", "wigle")
    far = STEPS.replace("    do wiggle\n    do wiggle", "    do wiggle\n    do elsewhere")
    ((_, _, message, note),) = diagnostics(far)
    assert message == "undefined steps block 'elsewhere'"
    assert note == "declare it: 'steps elsewhere' followed by its subtasks"


def test_a_do_inside_a_steps_block_is_checked_once() -> None:
    text = STEPS.replace("steps wiggle\n", "steps wiggle\n    do nope\n")
    at = line_of(text, "do nope")
    assert diagnostics(text) == [(at, 8, "undefined steps block 'nope'",
                                  "declare it: 'steps nope' followed by its subtasks")]


def test_do_naming_a_task_is_an_error() -> None:
    text = STEPS.replace("    do find_hole\n    hold", "    do screw\n    hold")
    at = line_of(text, "do screw")
    ((line, column, message, note),) = diagnostics(text)
    assert (line, column, message) == (at, 8, "'screw' is a task; 'do' takes a steps block")
    assert "'steps NAME'" in note


@pytest.mark.parametrize(
    ("blocks", "where", "cycle"),
    [
        ("steps a\n    do b\nsteps b\n    wait for 1 s\n    do a\n", "    do a", "a -> b -> a"),
        ("steps a\n    wait for 1 s\n    do a\n", "    do a", "a -> a"),
        ("steps a\n    do b\nsteps b\n    do c\nsteps c\n    do b\n", "    do b", "b -> c -> b"),
    ],
)
def test_a_cycle_of_steps_blocks_is_one_error_at_the_do_closing_it(blocks: str, where: str,
                                                                   cycle: str) -> None:
    text = HEAD + blocks + "task t\n    do a\n    do a\n"
    at = line_of(text, where, nth=2 if where == "    do b" else 1)
    assert diagnostics(text) == [(at, 8, f"'do {where.split()[-1]}' makes a cycle: {cycle}",
                                  "a steps block cannot do itself, directly or through another")]
    caret_under(rendered(text), f"t.skill:{at}:8: 'do", where.split()[-1])


def test_a_duplicate_steps_block_is_an_error_and_its_body_is_still_checked() -> None:
    text = STEPS.replace("\ntask screw", "\nsteps wiggle\n    wait for 1 mm\n\ntask screw")
    found = diagnostics(text)
    dup = line_of(text, "steps wiggle", nth=2)
    first = line_of(text, "steps wiggle")
    assert (dup, 7, f"duplicate steps block 'wiggle' (first defined at line {first})", "") \
        in found
    assert any(m.startswith("wait duration: mm is a length") for _, _, m, _ in found), found
    # the first one counts: the task still does the two rotations
    assert len(found) == 2


def test_terminate_inside_a_steps_block_is_an_error() -> None:
    text = STEPS.replace(WIGGLE, WIGGLE + "    terminate on after 5 s as done\n", 1)
    at = line_of(text, "terminate on after 5 s")
    assert diagnostics(text) == [(at, 5, "'terminate on' is task-level: it cannot be in steps "
                                  "wiggle", "it is watched during the whole task: write it in "
                                  "the task that does wiggle")]
    caret_under(rendered(text), f"t.skill:{at}:5:", "terminate")


def test_a_steps_block_without_subtasks_is_an_error() -> None:
    text = STEPS.replace("\nsteps wiggle\n" + WIGGLE, "\nsteps wiggle\n")
    at = line_of(text, "steps wiggle")
    assert diagnostics(text) == [(at, 7, "steps wiggle has no subtasks", "")]


@pytest.mark.parametrize("order", ["task first", "steps first"])
def test_a_task_and_a_steps_block_cannot_share_a_name(order: str) -> None:
    task, steps = "task wiggle\n    wait for 1 s\n", "steps wiggle\n" + WIGGLE
    blocks = task + steps if order == "task first" else steps + task
    text = HEAD + blocks + "task t\n    do wiggle\nmain t\n"
    later = "steps wiggle" if order == "task first" else "task wiggle"
    earlier = "task wiggle" if order == "task first" else "steps wiggle"
    kinds = ("steps block", "task") if order == "task first" else ("task", "steps block")
    assert diagnostics(text) == [(
        line_of(text, later), len(later.split()[0]) + 2,
        f"{kinds[0]} 'wiggle' has the name of the {kinds[1]} at line {line_of(text, earlier)}",
        "a task and a steps block cannot share a name: rename one")]


def test_main_and_stages_name_tasks_not_steps_blocks() -> None:
    text = STEPS.replace("main screw", "main find_hole").replace("task practise learn",
                                                                 "task wiggle learn")
    found = diagnostics(text)
    assert found == [
        (line_of(text, "task wiggle learn"), 21, "stage one: 'wiggle' is a steps block, not a "
         "task", "a stage practises a task: write a task with 'do wiggle' in it and name that"),
        (line_of(text, "main find_hole"), 6, "main: 'find_hole' is a steps block, not a task",
         "main runs a task: write a task with 'do find_hole' in it and name that")]
    caret_under(rendered(text), f"t.skill:{found[1][0]}:6: main", "find_hole")


def test_a_task_of_only_undefined_dos_is_that_error_alone() -> None:
    assert diagnostics("task t\n    do nothing\n") == [
        (2, 8, "undefined steps block 'nothing'",
         "declare it: 'steps nothing' followed by its subtasks")]


def test_blocks_doing_each_other_twice_over_are_refused_before_they_are_written_out() -> None:
    levels = ["steps s0\n    wait for 1 s\n"] + [
        f"steps s{k}\n    do s{k - 1}\n    do s{k - 1}\n" for k in range(1, 40)]
    text = "".join(levels) + "task t\n    do s39\n"  # 2^39 phases written out
    ((line, column, message, _),) = diagnostics(text)
    assert (line, column) == (line_of(text, "task t"), 6)
    assert message == (f"task t has {2**39} subtasks with its steps blocks written out "
                       "(at most 10000)")


# ---- fmt and show ----------------------------------------------------------------------------


def test_fmt_prints_steps_and_do_canonically_keeping_comments() -> None:
    messy = ("steps   find_hole   # the hole\n  move bolt_hand by x 2 mm speed 5 mm/s\n"
             "  # then down\n  approach bolt_hand speed 5 mm/s until force(bolt_hand,z)<-2 N\n"
             "# heads the task\ntask t do   find_hole  # inlined\n      do find_hole wait for 1 s\n"
             "  terminate on after 9 s\n")
    once = format_skill(parse(messy, "f.skill"))
    assert once == ("steps find_hole  # the hole\n"
                    "    move bolt_hand by x 2 mm speed 5 mm/s\n"
                    "    # then down\n"
                    "    approach bolt_hand speed 5 mm/s\n"
                    "        until force(bolt_hand, z) < -2 N\n"
                    "\n"
                    "# heads the task\n"
                    "task t\n"
                    "    do find_hole  # inlined\n"
                    "    do find_hole\n"
                    "    wait for 1 s\n"
                    "    terminate on after 9 s\n")
    assert format_skill(parse(once, "f.skill")) == once
    assert digest(compile_source(messy, "f.skill")) == digest(compile_source(once, "f.skill"))


def test_fmt_of_the_steps_skill_is_idempotent_and_keeps_the_program() -> None:
    once = format_skill(parse(STEPS, "s.skill"))
    assert once == STEPS  # written canonically above
    squeezed = re.sub(r"\n\n", "\n", STEPS).replace("    do ", "  do   ")
    assert format_skill(parse(squeezed, "s.skill")) == STEPS
    assert compile_source(squeezed, "s.skill").source_hash == compile_source(
        STEPS, "s.skill").source_hash


def test_show_groups_the_inlined_phases_under_their_do(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = STEPS.replace("    do find_hole\n" + NOTCH, "    do notch\n").replace(
        "\nsteps wiggle\n", "\nsteps notch\n    do find_hole\n" + NOTCH + "\nsteps wiggle\n")
    program = compile_source(text, "s.skill")
    assert phase_names(program, "screw") == SCREW_NAMES
    shown = show_program(program).splitlines()
    assert ("task screw: do notch [do find_hole [move, approach, spiral_search], notch_find], "
            "do wiggle [rotate, rotate_2], do wiggle [rotate_3, rotate_4]; terminate on seated"
            ) in shown
    assert "task practise: do find_hole [move, approach, spiral_search], hold" in shown
    written = show_program(compile_source(WRITTEN_OUT, "s.skill")).splitlines()
    assert "task screw: " + ", ".join(SCREW_NAMES) + "; terminate on seated" in written
    skill = tmp_path / "s.skill"
    skill.write_text(text)
    assert main(["show", str(skill)]) == 0
    assert "do wiggle [rotate_3, rotate_4]" in capsys.readouterr().out
