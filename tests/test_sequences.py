"""Reusable sequences of steps (`sequence NAME` ... `do NAME`): parse, inlining, phase names,
the digest of the written-out skill, every error (once, where it is written), fmt and show, and
run-time messages that say where an inlined phase is written and which `do`s brought it."""

from __future__ import annotations

import dataclasses
import json
import logging
import re
from pathlib import Path

import pytest
from lark import Lark
from lark import logger as lark_logger

from skilllang.cli import main
from skilllang.compile import SkillErrors, compile_file, compile_source
from skilllang.compile.digest import digest
from skilllang.compile.program import Program, describe_phase
from skilllang.compile.show import show_program
from skilllang.record import load_recording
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
# a sequence right after a learn clause's `halve every 2 steps`
SEQUENCES = (HEAD + "\nsequence find_hole  # off the rendezvous, down, around\n" + FIND_HOLE
             + "\nsequence wiggle\n" + WIGGLE
             + "\ntask screw\n    do find_hole\n" + NOTCH + "    do wiggle\n    do wiggle\n"
             + "    terminate on after 60 s as seated\n"
             + "\ntask practise\n    do find_hole\n    hold bolt_hand for 1 s using ZCtl\n\n"
             + TAIL)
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
    sequence NAME (recursively) and the sequences removed, done on the text."""
    blocks: dict[str, list[str]] = {}
    kept: list[str] = []
    current: list[str] | None = None
    for line in text.splitlines():
        match = re.match(r"sequence (\w+)", line)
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


def test_sequence_and_do_parse_with_their_positions() -> None:
    file = parse(SEQUENCES, "s.skill")
    blocks = [it for it in file.items if isinstance(it, ast.SequenceDecl)]
    assert [b.name.text for b in blocks] == ["find_hole", "wiggle"]
    find_hole = blocks[0]
    at = line_of(SEQUENCES, "sequence find_hole")
    assert (find_hole.name.span.line, find_hole.name.span.column) == (at, 10)
    assert [s.kind.text for s in find_hole.steps] == ["move", "approach", "spiral_search"]
    screw = next(it for it in file.items if isinstance(it, ast.TaskDecl))
    kinds = [type(s).__name__ for s in screw.steps]
    assert kinds == ["DoStep", "PhaseDecl", "DoStep", "DoStep", "Terminate"]
    do = screw.steps[0]
    assert isinstance(do, ast.DoStep) and do.name.text == "find_hole"
    assert (do.span.line, do.span.column) == (line_of(SEQUENCES, "    do find_hole"), 5)
    assert (do.name.span.line, do.name.span.column) == (do.span.line, 8)


def test_a_do_may_follow_a_subtask_without_an_arm_and_name_a_keyword_like_sequence() -> None:
    text = "sequence hold\n    wait for 1 s\ntask t\n    wait\n    do hold\n"
    task = parse(text, "k.skill").items[1]
    assert isinstance(task, ast.TaskDecl)
    assert [type(s).__name__ for s in task.steps] == ["PhaseDecl", "DoStep"]
    assert task.steps[1].name.text == "hold"  # type: ignore[union-attr]


def test_a_halving_without_its_steps_may_end_a_controller_right_before_a_sequence() -> None:
    """`steps` is optional after `halve every N`; with the block keyword `sequence` no word is
    shared, so the next line's sequence is read as one."""
    text = SEQUENCES.replace("halve every 2 steps\n", "halve every 2\n")
    assert text != SEQUENCES
    file = parse(text, "h.skill")
    assert [it.name.text for it in file.items if isinstance(it, ast.SequenceDecl)] == [
        "find_hole", "wiggle"]
    assert compile_source(text, "h.skill").source_hash == compile_source(
        SEQUENCES, "h.skill").source_hash


def lalr_conflicts(grammar: str, caplog: pytest.LogCaptureFixture) -> set[str]:
    """The conflicts Lark reports (on its logger, at debug level) building the LALR tables."""
    caplog.clear()
    lark_logger.addHandler(caplog.handler)
    try:
        with caplog.at_level(logging.DEBUG, logger=lark_logger.name):
            Lark(grammar, parser="lalr", debug=True)
    finally:
        lark_logger.removeHandler(caplog.handler)
    return {r.getMessage() for r in caplog.records if "conflict" in r.getMessage().lower()}


def test_the_grammar_has_no_conflicts(caplog: pytest.LogCaptureFixture) -> None:
    """LALR resolves a shift/reduce conflict silently (as shift), which would change how some
    file parses: the grammar has none. The check itself is shown to work on the grammar with
    the block keyword `steps`, which `halve every N` may end with."""
    grammar = data_path("grammar/skill.lark").read_text(encoding="utf-8")
    assert lalr_conflicts(grammar, caplog) == set()
    assert 'sequence_decl: "sequence" NAME step*' in grammar
    old = grammar.replace('sequence_decl: "sequence" NAME', 'sequence_decl: "steps" NAME')
    assert lalr_conflicts(old, caplog) == {
        "Shift/Reduce conflict for terminal STEPS: (resolving as shift)"}


# ---- compile ---------------------------------------------------------------------------------


def test_do_inlines_the_phases_numbered_over_the_whole_task() -> None:
    program = compile_source(SEQUENCES, "s.skill")
    assert phase_names(program, "screw") == SCREW_NAMES
    assert phase_names(program, "practise") == ["move", "approach", "spiral_search", "hold"]
    screw = program.tasks["screw"].phases
    approach = screw[1]
    assert approach.params == {"speed": pytest.approx(0.005)}
    assert [g.label for g in approach.guards] == ["contact", "no_contact"]
    # the phase points at where it is written, and knows the `do` that brought it
    assert approach.span is not None and approach.span.line == line_of(SEQUENCES, "    approach ")
    assert [(v.sequence, v.span.line) for v in approach.via] == [
        ("find_hole", line_of(SEQUENCES, "    do find_hole"))]
    assert screw[3].via == ()  # notch_find is written in the task
    first, second = screw[4].via, screw[6].via  # the two `do wiggle`
    assert first != second and [v.sequence for v in first + second] == ["wiggle", "wiggle"]
    assert [g.label for g in program.tasks["screw"].terminate] == ["seated"]


def test_inlining_gives_the_program_and_digest_of_the_skill_written_out() -> None:
    inlined = compile_source(SEQUENCES, "s.skill")
    written = compile_source(WRITTEN_OUT, "s.skill")
    assert write_out(SEQUENCES).count("do ") == 0
    assert digest(inlined) == digest(written)
    assert inlined.source_hash == written.source_hash
    assert inlined.source_hash == compile_source(write_out(SEQUENCES), "s.skill").source_hash
    for name in inlined.tasks:
        assert [digest(p) for p in inlined.tasks[name].phases] == [
            digest(p) for p in written.tasks[name].phases]
    # the provenance is there, and out of the digest
    assert any(p.via for p in inlined.tasks["screw"].phases)
    assert not any(p.via for p in written.tasks["screw"].phases)
    assert "via" not in digest(inlined.tasks["screw"].phases[0])
    # and what the phases do is in it: changing one inlined phase changes the hash
    changed = compile_source(SEQUENCES.replace("speed 5 mm/s\n", "speed 6 mm/s\n"), "s.skill")
    assert changed.source_hash != inlined.source_hash


def test_screw_skill_is_written_with_sequences_and_compiles_as_written_out() -> None:
    """Its recorded digest is checked with the other shipped skills' (test_marginal_rules)."""
    path = REPO / "skills" / "screw.skill"
    text = path.read_text(encoding="utf-8")
    assert "sequence find_hole" in text and text.count("do find_hole") >= 2
    program = compile_file(path)
    written = compile_source(write_out(text), str(path))
    assert "do " not in write_out(text)
    assert digest(program) == digest(written)
    assert program.source_hash == written.source_hash
    assert phase_names(program, "small_turns") == [
        "move", "approach", "spiral_search", "rotate", "rotate_2", "rotate_3", "rotate_4",
        "move_2"]  # the end check: the tip still in the hole's mouth


def test_sequences_nest_and_one_may_be_done_by_several_sequences() -> None:
    text = (HEAD + "\nsequence hole\n" + FIND_HOLE + "\nsequence notch\n    do hole\n" + NOTCH
            + "\nsequence both_ways\n    do wiggle\n    do notch\n    do wiggle\n"
            + "\nsequence wiggle\n" + WIGGLE
            + "\ntask screw\n    do both_ways\n    hold bolt_hand for 1 s\n")
    program = compile_source(text, "n.skill")
    assert phase_names(program, "screw") == ["rotate", "rotate_2", "move", "approach",
                                             "spiral_search", "notch_find", "rotate_3",
                                             "rotate_4", "hold"]
    via = [[v.sequence for v in p.via] for p in program.tasks["screw"].phases]
    assert via == [["both_ways", "wiggle"]] * 2 + [["both_ways", "notch", "hole"]] * 3 + [
        ["both_ways", "notch"], ["both_ways", "wiggle"], ["both_ways", "wiggle"], []]
    flat = ("task screw\n" + WIGGLE + FIND_HOLE + NOTCH + WIGGLE + "    hold bolt_hand for 1 s\n")
    assert program.source_hash == compile_source(HEAD + flat, "n.skill").source_hash


def test_an_unused_sequence_is_checked_and_changes_nothing() -> None:
    used = compile_source(WRITTEN_OUT, "s.skill")
    with_unused = WRITTEN_OUT.replace("\ncurriculum", "\nsequence spare\n    wait for 1 s\n"
                                      "\ncurriculum")
    assert compile_source(with_unused, "s.skill").source_hash == used.source_hash
    bad = with_unused.replace("wait for 1 s", "wait for 1 N")
    ((line, column, message, _),) = diagnostics(bad)
    assert (line, column) == (line_of(bad, "wait for 1 N"), 16)  # at the unit
    assert message == "wait duration: N is a force (N), expected a time (s)"


# ---- errors ----------------------------------------------------------------------------------


def test_an_error_in_a_sequence_is_reported_once_where_it_is_written() -> None:
    # find_hole is done by two tasks: its wrong unit is one error, at its line in the sequence
    text = SEQUENCES.replace("pitch 0.5 mm speed 2 mm/s", "pitch 0.5 mm speed 2 N")
    found = diagnostics(text)
    assert [(line, message) for line, _, message, _ in found] == [
        (line_of(text, "speed 2 N"), "spiral_search speed: N is a force (N), expected a speed "
         "(mm/s)")]
    lines = rendered(text)
    caret_under(lines, f"t.skill:{found[0][0]}:{found[0][1]}: spiral_search speed", "N")


def test_an_undefined_do_is_an_error_with_a_suggestion() -> None:
    text = SEQUENCES.replace("    do wiggle\n    do wiggle", "    do wiggle\n    do wigle")
    at = line_of(text, "do wigle")
    assert diagnostics(text) == [(at, 8, "undefined sequence 'wigle' (did you mean "
                                  "'wiggle'?)", "")]
    caret_under(rendered(text), f"t.skill:{at}:8: undefined sequence", "wigle")
    far = SEQUENCES.replace("    do wiggle\n    do wiggle", "    do wiggle\n    do elsewhere")
    ((_, _, message, note),) = diagnostics(far)
    assert message == "undefined sequence 'elsewhere'"
    assert note == "declare it: 'sequence elsewhere' followed by its subtasks"


def test_a_do_inside_a_sequence_is_checked_once() -> None:
    text = SEQUENCES.replace("sequence wiggle\n", "sequence wiggle\n    do nope\n")
    at = line_of(text, "do nope")
    assert diagnostics(text) == [(at, 8, "undefined sequence 'nope'",
                                  "declare it: 'sequence nope' followed by its subtasks")]


def test_do_naming_a_task_is_an_error() -> None:
    text = SEQUENCES.replace("    do find_hole\n    hold", "    do screw\n    hold")
    at = line_of(text, "do screw")
    ((line, column, message, note),) = diagnostics(text)
    assert (line, column, message) == (at, 8, "'screw' is a task; 'do' takes a sequence")
    assert "'sequence NAME'" in note


@pytest.mark.parametrize(
    ("blocks", "where", "cycle"),
    [
        ("sequence a\n    do b\nsequence b\n    wait for 1 s\n    do a\n", "    do a",
         "a -> b -> a"),
        ("sequence a\n    wait for 1 s\n    do a\n", "    do a", "a -> a"),
        ("sequence a\n    do b\nsequence b\n    do c\nsequence c\n    do b\n", "    do b",
         "b -> c -> b"),
    ],
)
def test_a_cycle_of_sequences_is_one_error_at_the_do_closing_it(blocks: str, where: str,
                                                                 cycle: str) -> None:
    text = HEAD + blocks + "task t\n    do a\n    do a\n"
    at = line_of(text, where, nth=2 if where == "    do b" else 1)
    assert diagnostics(text) == [(at, 8, f"'do {where.split()[-1]}' makes a cycle: {cycle}",
                                  "a sequence cannot do itself, directly or through another")]
    caret_under(rendered(text), f"t.skill:{at}:8: 'do", where.split()[-1])


def test_a_duplicate_sequence_is_an_error_and_its_body_is_still_checked() -> None:
    text = SEQUENCES.replace("\ntask screw", "\nsequence wiggle\n    wait for 1 mm\n\ntask screw")
    found = diagnostics(text)
    dup = line_of(text, "sequence wiggle", nth=2)
    first = line_of(text, "sequence wiggle")
    assert (dup, 10, f"duplicate sequence 'wiggle' (first defined at line {first})", "") \
        in found
    assert any(m.startswith("wait duration: mm is a length") for _, _, m, _ in found), found
    # the first one counts: the task still does the two rotations
    assert len(found) == 2


def test_terminate_inside_a_sequence_is_an_error() -> None:
    text = SEQUENCES.replace(WIGGLE, WIGGLE + "    terminate on after 5 s as done\n", 1)
    at = line_of(text, "terminate on after 5 s")
    assert diagnostics(text) == [(at, 5, "'terminate on' is task-level: it cannot be in "
                                  "sequence wiggle", "it is watched during the whole task: "
                                  "write it in the task that does wiggle")]
    caret_under(rendered(text), f"t.skill:{at}:5:", "terminate")


def test_a_sequence_without_subtasks_is_an_error() -> None:
    text = SEQUENCES.replace("\nsequence wiggle\n" + WIGGLE, "\nsequence wiggle\n")
    at = line_of(text, "sequence wiggle")
    assert diagnostics(text) == [(at, 10, "sequence wiggle has no subtasks", "")]


@pytest.mark.parametrize("order", ["task first", "sequence first"])
def test_a_task_and_a_sequence_cannot_share_a_name(order: str) -> None:
    task, sequence = "task wiggle\n    wait for 1 s\n", "sequence wiggle\n" + WIGGLE
    blocks = task + sequence if order == "task first" else sequence + task
    text = HEAD + blocks + "task t\n    do wiggle\nmain t\n"
    later = "sequence wiggle" if order == "task first" else "task wiggle"
    earlier = "task wiggle" if order == "task first" else "sequence wiggle"
    kinds = ("sequence", "task") if order == "task first" else ("task", "sequence")
    assert diagnostics(text) == [(
        line_of(text, later), len(later.split()[0]) + 2,
        f"{kinds[0]} 'wiggle' has the name of the {kinds[1]} at line {line_of(text, earlier)}",
        "a task and a sequence cannot share a name: rename one")]


def test_main_and_stages_name_tasks_not_sequences() -> None:
    text = SEQUENCES.replace("main screw", "main find_hole").replace("task practise learn",
                                                                 "task wiggle learn")
    found = diagnostics(text)
    assert found == [
        (line_of(text, "task wiggle learn"), 21, "stage one: 'wiggle' is a sequence, not a task",
         "a stage practises a task: write a task with 'do wiggle' in it and name that"),
        (line_of(text, "main find_hole"), 6, "main: 'find_hole' is a sequence, not a task",
         "main runs a task: write a task with 'do find_hole' in it and name that")]
    caret_under(rendered(text), f"t.skill:{found[1][0]}:6: main", "find_hole")


def test_a_task_of_only_undefined_dos_is_that_error_alone() -> None:
    assert diagnostics("task t\n    do nothing\n") == [
        (2, 8, "undefined sequence 'nothing'",
         "declare it: 'sequence nothing' followed by its subtasks")]


def test_sequences_doing_each_other_twice_over_are_refused_before_they_are_written_out() -> None:
    levels = ["sequence s0\n    wait for 1 s\n"] + [
        f"sequence s{k}\n    do s{k - 1}\n    do s{k - 1}\n" for k in range(1, 40)]
    text = "".join(levels) + "task t\n    do s39\n"  # 2^39 phases written out
    ((line, column, message, _),) = diagnostics(text)
    assert (line, column) == (line_of(text, "task t"), 6)
    assert message == (f"task t has {2**39} subtasks with its sequences written out "
                       "(at most 10000)")


# ---- fmt and show ----------------------------------------------------------------------------


def test_fmt_prints_sequence_and_do_canonically_keeping_comments() -> None:
    messy = ("sequence   find_hole   # the hole\n  move bolt_hand by x 2 mm speed 5 mm/s\n"
             "  # then down\n  approach bolt_hand speed 5 mm/s until force(bolt_hand,z)<-2 N\n"
             "# heads the task\ntask t do   find_hole  # inlined\n      do find_hole wait for 1 s\n"
             "  terminate on after 9 s\n")
    once = format_skill(parse(messy, "f.skill"))
    assert once == ("sequence find_hole  # the hole\n"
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


def test_fmt_of_the_sequences_skill_is_idempotent_and_keeps_the_program() -> None:
    once = format_skill(parse(SEQUENCES, "s.skill"))
    assert once == SEQUENCES  # written canonically above
    squeezed = re.sub(r"\n\n", "\n", SEQUENCES).replace("    do ", "  do   ")
    assert format_skill(parse(squeezed, "s.skill")) == SEQUENCES
    assert compile_source(squeezed, "s.skill").source_hash == compile_source(
        SEQUENCES, "s.skill").source_hash


def test_show_groups_the_inlined_phases_under_their_do(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = SEQUENCES.replace("    do find_hole\n" + NOTCH, "    do notch\n").replace(
        "\nsequence wiggle\n",
        "\nsequence notch\n    do find_hole\n" + NOTCH + "\nsequence wiggle\n")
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


# ---- run-time messages -----------------------------------------------------------------------


def test_describe_phase_gives_where_the_phase_is_written_and_the_dos_that_inlined_it() -> None:
    program = compile_source(SEQUENCES, "s.skill")
    screw = program.tasks["screw"].phases
    notch = line_of(SEQUENCES, "    notch_find ")
    assert describe_phase(screw[3]) == f"phase 'notch_find' (notch_find at s.skill:{notch}:5)"
    approach, do = line_of(SEQUENCES, "    approach "), line_of(SEQUENCES, "    do find_hole")
    assert describe_phase(screw[1]) == (
        f"phase 'approach' (approach at s.skill:{approach}:5 in sequence find_hole, "
        f"done by `do find_hole` at s.skill:{do}:5)")
    # rotate_3 is the first rotation of wiggle again: the second `do wiggle` tells them apart
    rotate, second = line_of(SEQUENCES, "    rotate "), line_of(SEQUENCES, "    do wiggle", 2)
    assert describe_phase(screw[6]) == (
        f"phase 'rotate_3' (rotate at s.skill:{rotate}:5 in sequence wiggle, "
        f"done by `do wiggle` at s.skill:{second}:5)")
    # a phase built in code has no position: the name and kind alone, as before positions
    assert describe_phase(dataclasses.replace(screw[1], span=None)) == (
        "phase 'approach' (approach)")


def test_describe_phase_follows_nested_dos_from_the_phase_out_to_the_task() -> None:
    text = (HEAD + "\nsequence hole\n" + FIND_HOLE + "\nsequence notch\n    do hole\n" + NOTCH
            + "\ntask screw\n    do notch\n")
    spiral = compile_source(text, "n.skill").tasks["screw"].phases[2]
    assert spiral.name == "spiral_search"
    assert describe_phase(spiral) == (
        f"phase 'spiral_search' (spiral_search at n.skill:{line_of(text, '    spiral_search')}:5"
        f" in sequence hole, done by `do hole` at n.skill:{line_of(text, '    do hole')}:5"
        f" in sequence notch, done by `do notch` at n.skill:{line_of(text, '    do notch')}:5)")


# An approach in a sequence done by a sequence, which gives up after 0.2 s: far above the block,
# it fails at once on the real cell.
GIVES_UP = """skill gives_up

sequence reach
    approach bolt_hand speed 5 mm/s
        until force(bolt_hand, z) < -2 N as contact
        fail after 0.2 s as too_slow

sequence start
    wait for 0.1 s
    do reach

task t
    do start
main t
"""


def test_a_failure_inside_a_sequence_names_its_line_and_the_dos_on_the_real_cell(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    skill, rrd = tmp_path / "gives_up.skill", tmp_path / "gives_up.rrd"
    skill.write_text(GIVES_UP)
    code = main(["run", str(skill), "--record", str(rrd), "--json"])
    out, err = capsys.readouterr()
    assert code == 1
    at, reach, start = (f"{skill}:{line_of(GIVES_UP, f'    {written}')}:5"
                        for written in ("approach ", "do reach", "do start"))
    where = (f"phase 'approach' (approach at {at} in sequence reach, done by `do reach` at "
             f"{reach} in sequence start, done by `do start` at {start})")
    cause = f"{where}: fail guard 'too_slow' fired (time-out 0.2 s)"
    doc = json.loads(out)
    step = doc["practice"][0]
    assert (doc["cause"], step["cause"]) == (cause, cause)
    assert (step["phase"], step["phase_source"]) == ("approach", at)
    assert err.strip() == f"skilllang run: failed: {cause}"
    assert "\n" not in cause
    # the recording: the fail guard's event and the abort name the phase the same way
    rec = load_recording(rrd)
    assert [(e.label, e.message) for e in rec.events()] == [
        ("too_slow", f"{where}: fail guard time-out 0.2 s"), ("abort", f"{where}: too_slow")]
    assert rec.practice_summaries()[0]["phase_source"] == at
