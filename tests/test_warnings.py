"""Compiler warnings: what they find, where, how they print, and that they change nothing else
(the digest, the exit codes of files without them, `run --json`'s one object)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from skilllang.cli import main
from skilllang.compile import SkillErrors, compile_file, compile_source, content_hash
from skilllang.compile.digest import digest
from skilllang.syntax.diagnostics import Diagnostic, Diagnostics, render

REPO = Path(__file__).resolve().parents[1]

# Clean: every declaration is used (the control of every test below).
BASE = """skill w
input E: force_error(bolt_hand, z) in [-1 N, 1 N] granularity 3
    terms N, Z, P
output M: translate(bolt_hand, z) in mm
    singletons Up = 0.1 mm
controller C: M from E
    IF E IS P THEN M Up
    learn rule a rate 0.01 mm/N
task t
    hold bolt_hand for 0.2 s force z = -1 N using C
main t
"""

Warning = tuple[int, int, str, str]


def warned(text: str) -> list[Warning]:
    """(line, column, message, note) of each warning of a file that compiles, in order."""
    return [(d.line, d.column, d.message, d.note) for d in compile_source(text, "w.skill").warnings]


def messages(text: str) -> list[str]:
    return [m for _, _, m, _ in warned(text)]


def line_of(text: str, start: str) -> int:
    """The 1-based number of the first line starting with `start`."""
    return next(i for i, ln in enumerate(text.split("\n"), 1) if ln.startswith(start))


def test_the_base_skill_has_no_warnings() -> None:
    assert warned(BASE) == []


@pytest.mark.parametrize("path", sorted((REPO / "skills").glob("*.skill")), ids=lambda p: p.name)
def test_shipped_skills_have_no_warnings(path: Path) -> None:
    assert compile_file(path).warnings.headlines() == []


# ---- 1. sequences ----------------------------------------------------------------------------

def test_a_sequence_no_task_does_warns_at_its_name() -> None:
    text = BASE + "sequence idle\n    wait for 1 s\n"
    note = "no task does it: write 'do idle' where its subtasks go, or remove it"
    assert warned(text) == [(line_of(text, "sequence idle"), 10, "sequence idle is never done",
                             note)]
    used = text.replace("task t\n", "task t\n    do idle\n")
    assert warned(used) == []


def test_a_sequence_only_an_unused_sequence_does_is_unused_too() -> None:
    text = BASE + "sequence inner\n    wait for 1 s\nsequence outer\n    do inner\n"
    assert warned(text) == [
        (line_of(text, "sequence inner"), 10, "sequence inner is never done",
         "only sequence outer does it, and no task does that"),
        (line_of(text, "sequence outer"), 10, "sequence outer is never done",
         "no task does it: write 'do outer' where its subtasks go, or remove it")]
    # a task doing the outer one uses both: `do` is followed through sequences
    assert warned(text.replace("task t\n", "task t\n    do outer\n")) == []


def test_the_linter_ends_on_a_cycle_of_unused_sequences() -> None:
    text = BASE + "sequence a\n    do b\nsequence b\n    do a\n"
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "w.skill")
    assert [d.message for d in info.value.diagnostics] == ["'do a' makes a cycle: a -> b -> a"]
    assert [d.message for d in info.value.warnings] == ["sequence a is never done",
                                                        "sequence b is never done"]


# ---- 2. controllers --------------------------------------------------------------------------

IDLE = BASE.replace("task t\n", "controller C2: M from E\n    IF E IS N THEN M Up\ntask t\n")


def test_a_controller_no_subtask_uses_warns_at_its_name() -> None:
    note = "it can never act or learn: add 'using C2' to a subtask, or remove it"
    assert warned(IDLE) == [(line_of(IDLE, "controller C2"), 12,
                             "controller C2 is active in no subtask of any task", note)]
    used = IDLE + "task u\n    hold bolt_hand for 1 s using C2\ncurriculum\n    stage s: task u\n"
    assert warned(used) == []


def test_a_controller_used_through_a_sequence_is_active() -> None:
    text = IDLE.replace("task t\n", "sequence s\n    hold bolt_hand for 1 s using C2\n"
                        "task t\n    do s\n")
    assert warned(text) == []


def test_a_controller_only_an_unused_sequence_uses_is_idle_and_says_so() -> None:
    text = IDLE + "sequence s\n    hold bolt_hand for 1 s using C2\n"
    assert warned(text) == [
        (line_of(text, "controller C2"), 12, "controller C2 is active in no subtask of any task",
         "only sequence s uses it, and no task does that"),
        (line_of(text, "sequence s"), 10, "sequence s is never done",
         "no task does it: write 'do s' where its subtasks go, or remove it")]


# ---- 3. variables ----------------------------------------------------------------------------

def test_an_active_controller_with_no_rules_and_no_learning_warns_at_its_name() -> None:
    """Every vertex stays 0: the subtasks that use it are corrected by nothing."""
    text = BASE.replace("    IF E IS P THEN M Up\n    learn rule a rate 0.01 mm/N\n", "")
    assert warned(text) == [(6, 12, "controller C has no rules and does not learn, so its "
                             "output is always 0", "write its IF ... THEN rules, or a 'learn' "
                             "clause for it to learn them")]
    # rules, or a learn clause to learn them from zero, are each fine
    assert warned(BASE.replace("    IF E IS P THEN M Up\n", "")) == []
    assert warned(BASE.replace("    learn rule a rate 0.01 mm/N\n", "")) == []
    # an idle one has its one warning, not this as well
    idle = text.replace(" using C", "")
    assert messages(idle) == ["controller C is active in no subtask of any task"]


def test_an_input_no_controller_reads_warns_at_its_name() -> None:
    text = BASE.replace("output M", "input F: force(bolt_hand, x) in [-1 N, 1 N] granularity 3\n"
                        "    terms A, B, Q\noutput M")
    assert warned(text) == [(3 + 1, 7, "input F is read by no controller",
                             "name it after 'from' in a controller, or remove it")]
    assert warned(text.replace("controller C: M from E", "controller C: M from E, F")) == []


def test_an_output_no_controller_drives_warns_at_its_name() -> None:
    text = BASE.replace("controller C", "output M2: rotate(bolt_hand) in deg\n"
                        "    singletons On = 1 deg\ncontroller C")
    assert warned(text) == [(6, 8, "output M2 is driven by no controller",
                             "write 'controller NAME: M2 from ...', or remove it")]


def test_the_variables_of_an_idle_controller_count_as_used() -> None:
    # one mistake, one warning: the idle controller's, not one per variable of it as well
    text = IDLE.replace("controller C2: M from E", "controller C2: M2 from F").replace(
        "IF E IS N THEN M Up", "IF F IS A THEN M2 On").replace(
        "controller C:", "input F: force(bolt_hand, x) in [-1 N, 1 N] granularity 3\n"
        "    terms A, B, Q\noutput M2: rotate(bolt_hand) in deg\n    singletons On = 1 deg\n"
        "controller C:")
    assert messages(text) == ["controller C2 is active in no subtask of any task"]


# ---- 4. tasks --------------------------------------------------------------------------------

def test_a_task_that_is_neither_main_nor_practised_warns_at_its_name() -> None:
    text = BASE + "task u\n    wait for 1 s\n"
    assert warned(text) == [(line_of(text, "task u"), 6,
                             "task u never runs: it is not main and no stage practises it",
                             "name it in 'main' or in a stage, or make it a sequence that a task "
                             "does")]
    assert warned(text + "curriculum\n    stage s: task u\n") == []
    assert warned(text.replace("main t", "main u") + "curriculum\n    stage s: task t\n") == []


def test_a_single_task_without_main_is_main() -> None:
    assert warned(BASE.replace("main t\n", "")) == []


def test_a_main_that_names_no_task_leaves_the_tasks_unwarned() -> None:
    # `main t2` (a slip for t) and `main s` (a sequence) are errors of their own: what runs is
    # not known, so "task t never runs: it is not main" would only repeat them, wrongly
    for line in ("main t2", "main s"):
        text = BASE.replace("main t", line) + "sequence s\n    wait for 1 s\n"
        with pytest.raises(SkillErrors) as info:
            compile_source(text, "w.skill")
        assert [d.line for d in info.value.diagnostics] == [line_of(text, "main")]
        assert not [w for w in info.value.warnings if "never runs" in w.message]


def test_two_tasks_without_main_are_an_error_not_also_a_warning() -> None:
    text = BASE.replace("main t\n", "") + "task u\n    wait for 1 s\n"
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "w.skill")
    assert [d.message for d in info.value.diagnostics] == ["which task is the main one?"]
    assert len(info.value.warnings) == 0


# ---- 5. a stage learning a controller its task does not activate ----------------------------

STAGED = BASE + "task u\n    wait for 1 s\ncurriculum\n    stage s: task u learn C\n"


def test_a_stage_learning_a_controller_its_task_never_activates_warns_at_the_name() -> None:
    line = line_of(STAGED, "    stage s")
    assert warned(STAGED) == [(line, 27, "stage s learns C, but task u never activates it",
                               "so this stage teaches it nothing")]
    halving = STAGED.replace("rate 0.01 mm/N", "rate 0.01 mm/N halve every 2 steps")
    assert warned(halving)[0][3] == ("so this stage teaches it nothing, yet counts toward "
                                     "halving its rate")
    active = STAGED.replace("    wait for 1 s\n", "    hold bolt_hand for 1 s using C\n")
    assert warned(active) == []


def test_a_stage_repeating_until_settled_that_learns_nothing_warns_at_until() -> None:
    active = STAGED.replace("    wait for 1 s\n", "    hold bolt_hand for 1 s using C\n")
    settling = active.replace("stage s: task u learn C", "stage s: task u learn C repeat 4 "
                              "until settled")
    assert warned(settling) == []
    idle = active.replace("stage s: task u learn C", "stage s: task u repeat 4 until settled")
    line = line_of(idle, "    stage s")
    col = idle.splitlines()[line - 1].index("until settled") + 1
    assert warned(idle) == [(line, col, "stage s repeats until settled but learns no controller",
                             "nothing learns to lower its force error: name the controllers "
                             "with 'learn', or give a plain 'repeat N'")]


def test_a_controller_active_only_in_approach_learns_nothing_there() -> None:
    text = STAGED.replace("    wait for 1 s\n", "    approach bolt_hand speed 1 mm/s using C\n"
                          "        until force(bolt_hand, z) < -1 N\n")
    assert messages(text) == ["stage s learns C, but task u activates it only in approach, "
                              "where no controller learns"]


def test_a_stage_learning_an_idle_controller_adds_no_second_warning() -> None:
    learning = "IF E IS N THEN M Up\n    learn rule a rate 0.01 mm/N\n"
    text = IDLE.replace("IF E IS N THEN M Up\n", learning) + (
        "curriculum\n    stage s: task t learn C2\n")
    assert messages(text) == ["controller C2 is active in no subtask of any task"]


# ---- 6. a guard condition that holds always or never -----------------------------------------


def with_guard(guard: str) -> str:
    return BASE.replace("using C\n", f"using C\n        {guard}\n")


@pytest.mark.parametrize(("guard", "message"), [
    ("fail if |force(bolt_hand, x)| < -2 N as never",
     "|force(bolt_hand, x)| < -2 N never holds, so this guard never fires"),
    ("until |torque(bolt_hand, z)| <= -0.1 N*m", "never holds"),
    ("until |force(bolt_hand, x)| < 0 N", "never holds"),  # |x| < 0: nothing is
    ("until travel(bolt_hand) < -1 mm", "travel(bolt_hand) < -1 mm never holds"),
    ("until |force(bolt_hand, x)| > -2 N", "always holds, so this guard fires at once"),
    ("until |force(bolt_hand, x)| >= 0 N for 0.1 s",
     "always holds, so this guard fires as soon as its 'for' has passed"),
    ("until time >= 0 s and force(bolt_hand, z) < -1 N",
     "time >= 0 s always holds, so it adds nothing to this guard"),
])
def test_a_guard_condition_that_cannot_depend_on_the_cell_warns(guard: str, message: str) -> None:
    text = with_guard(guard)
    found = warned(text)
    assert len(found) == 1, found
    line, column, got, note = found[0]
    assert line == line_of(text, "        " + guard.split()[0]) and message in got
    assert column == 9 + guard.index(next(w for w in ("|", "travel", "time") if w in guard))
    assert "never negative" in note


@pytest.mark.parametrize("guard", [
    "until |force(bolt_hand, x)| > 2 N",  # the usual ones
    "until force(bolt_hand, z) < -2 N",  # a signed signal may be negative
    "until |force(bolt_hand, x)| < 0.5 N",
    "until |force(bolt_hand, x)| >= 0.1 N",
    "until time > 0 s",  # false in the phase's first cycle
    "until travel(bolt_hand) > 0 mm",
])
def test_a_guard_condition_the_cell_decides_does_not_warn(guard: str) -> None:
    assert warned(with_guard(guard)) == []


def test_a_terminate_guard_and_one_in_a_sequence_are_checked_too() -> None:
    text = (BASE.replace("task t\n", "sequence s\n    hold bolt_hand for 0.1 s\n"
                         "        until |force(bolt_hand, x)| < -1 N\ntask t\n    do s\n")
            .replace("main t", "    terminate on time < 0 s\nmain t"))
    assert [(ln, m.split(" never")[0]) for ln, _, m, _ in warned(text)] == [
        (line_of(text, "        until |force"), "|force(bolt_hand, x)| < -1 N"),
        (line_of(text, "    terminate"), "time < 0 s"),
    ]


# ---- rendering and order ---------------------------------------------------------------------

def test_a_warning_renders_with_warning_before_its_message_and_an_error_as_before() -> None:
    source = "skill w\ninput F: x\n"
    warning = Diagnostic("w.skill", 2, 7, "input F is read by no controller", "a note", "warning")
    assert render(warning, source) == ("w.skill:2:7: warning: input F is read by no controller\n"
                                       "    input F: x\n"
                                       "          ^\n"
                                       "    a note")
    error = dataclasses.replace(warning, severity="error")
    assert Diagnostic("w.skill", 2, 7, "m").severity == "error"  # the default
    assert render(error, source).split("\n")[0] == "w.skill:2:7: input F is read by no controller"
    assert warning.headline() == "w.skill:2:7: warning: input F is read by no controller"


def test_errors_and_warnings_are_reported_together_in_position_order() -> None:
    text = (BASE.replace("granularity 3", "granularity 3 order 9")  # an error on line 2
            .replace("output M", "input F: force(bolt_hand, x) in [-1 N, 1 N] granularity 3\n"
                     "    terms A, B, Q\noutput M")  # a warning on line 4
            .replace("hold bolt_hand for 0.2 s", "hold bolt_hand for 0.2 mm"))  # an error
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "w.skill")
    heads = [ln for ln in info.value.render().split("\n") if not ln.startswith(" ")]
    assert [re.sub(r": .*", "", h.split("w.skill:", 1)[1]) for h in heads] == [
        "2:71", "4:7", "12:28"]
    assert heads[1] == "w.skill:4:7: warning: input F is read by no controller"
    assert all(d.severity == "error" for d in info.value.diagnostics)  # the errors
    assert [d.severity for d in info.value.warnings] == ["warning"]


# ---- the digest ------------------------------------------------------------------------------

def test_warnings_are_no_part_of_the_digest_or_of_equality() -> None:
    unused = BASE.replace("output M", "input F: force(bolt_hand, x) in [-1 N, 1 N] "
                          "granularity 3\n    terms A, B, Q\noutput M")
    warns, clean = compile_source(unused, "w.skill"), compile_source(BASE, "w.skill")
    assert len(warns.warnings) == 1 and len(clean.warnings) == 0
    # an unused input is not compiled into the program, and its warning is not hashed
    assert warns.source_hash == clean.source_hash
    assert digest(warns) == digest(clean)
    silent = dataclasses.replace(warns, warnings=Diagnostics())
    assert content_hash(silent) == content_hash(warns) == warns.source_hash
    assert silent == warns


# ---- the command line ------------------------------------------------------------------------

def write(tmp_path: Path, text: str, name: str = "w.skill") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


UNUSED = BASE + "sequence idle\n    wait for 1 s\n"


def test_check_with_only_warnings_exits_0_and_with_strict_1(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, UNUSED)
    assert main(["check", str(path)]) == 0
    out, err = capsys.readouterr()
    assert err.startswith(f"{path}:{line_of(UNUSED, 'sequence idle')}:10: warning: sequence idle "
                          "is never done\n")
    assert out == (f"{path}: ok (1 controller, 1 vertex set by rules, 1 task, "
                   "0 curriculum stages, 1 warning)\n")
    assert main(["check", "--strict", str(path)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "warning: sequence idle is never done" in err
    assert err.endswith(f"{path}: not ok, 1 warning under --strict\n"), err
    assert main(["check", "-q", str(path)]) == 0
    out, err = capsys.readouterr()
    assert out == "" and "warning: sequence idle is never done" in err
    clean = write(tmp_path, BASE, "clean.skill")
    assert main(["check", "--strict", str(clean)]) == 0  # --strict fails warnings, not all files
    out, err = capsys.readouterr()
    assert err == "" and out.startswith(f"{clean}: ok (") and "warning)" not in out


def test_the_documented_warning_example_holds(tmp_path: Path, capsys) -> None:
    doc = (REPO / "docs" / "language.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```\n(.*?)```", doc, re.S)
    whole = next(b for b in blocks if b.startswith("skill press"))
    settle = "task settle\n    hold bolt_hand for 1 s force z = -3 N using ZCtl\n\n"
    path = write(tmp_path, whole.replace("curriculum\n", settle + "curriculum\n"), "press.skill")
    assert main(["check", str(path)]) == 0
    out, err = capsys.readouterr()
    documented = next(b for b in blocks if b.startswith("$ skilllang check press.skill"))
    assert (err + out).replace(str(path), "press.skill") == documented.split("\n", 1)[1]


def test_show_prints_warnings_on_stderr_only(tmp_path: Path, capsys) -> None:
    assert main(["show", str(write(tmp_path, UNUSED))]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("skill w (") and "warning:" not in out
    assert "warning: sequence idle is never done" in err


@pytest.mark.parametrize("command", [["run", "--practice", "1"],
                                     ["compare", "--practice", "1", "--baseline", "none"]])
def test_run_and_compare_json_stay_one_object_with_the_warnings(command, tmp_path: Path,
                                                                capsys) -> None:
    """A short run on the real cell (0.2 s simulated): the warnings go to stderr, once, before
    the run, and into the one JSON object on stdout."""
    path = write(tmp_path, UNUSED)
    code = main([command[0], str(path), *command[1:], "--json",
                 "--record", str(tmp_path / "w.rrd")])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)  # the whole of stdout: one object, nothing else
    line = line_of(UNUSED, "sequence idle")
    assert doc["warnings"] == [f"{path}:{line}:10: warning: sequence idle is never done"]
    assert err.count("warning: sequence idle is never done") == 1
    clean = write(tmp_path, BASE, "clean.skill")
    assert main([command[0], str(clean), *command[1:], "--json",
                 "--record", str(tmp_path / "c.rrd")]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["warnings"] == [] and "warning:" not in err


def test_a_misspelt_using_gets_its_error_and_no_idle_warning_for_the_controller_meant() -> None:
    """`using ZCtrl` for ZCtl: the error suggests ZCtl; warnings that ZCtl is idle, or that a
    stage teaches it nothing, would only repeat it. A name close to no controller leaves the
    real one idle, and warned about."""
    named = (BASE.replace("controller C:", "controller ZCtl:")
             + "curriculum\n    stage s: task t learn ZCtl\n")

    def found(text: str) -> tuple[list[str], list[str]]:
        with pytest.raises(SkillErrors) as info:
            compile_source(text, "w.skill")
        return ([d.message for d in info.value.diagnostics],
                [d.message for d in info.value.warnings])

    errors, warns = found(named.replace("using C", "using ZCtrl"))
    assert any("undefined controller 'ZCtrl' (did you mean 'ZCtl'?)" in e for e in errors)
    assert warns == []
    errors, warns = found(named.replace("using C", "using Unrelated"))
    assert not any("did you mean" in e for e in errors)
    assert warns == ["controller ZCtl is active in no subtask of any task"]


# ---- subtasks that can only end by failing ---------------------------------------------------

APPROACH = "    approach bolt_hand speed 5 mm/s\n"


@pytest.mark.parametrize(("steps", "warns"), [
    (APPROACH, True),
    (APPROACH + "        until force(bolt_hand, z) < -1 N as contact\n", False),
    (APPROACH + "        until after 5 s\n", False),  # a time-out that ends it as done
    (APPROACH + "        fail after 5 s\n", True),  # ends it, but as a failure
    (APPROACH + "    terminate on force(bolt_hand, z) < -3 N\n", False),
    ("    hold bolt_hand\n", True),
    ("    hold bolt_hand for 1 s\n", False),
    ("    spiral_search both radius 3 mm pitch 1 mm speed 2 mm/s\n", True),
    ("    move bolt_hand by z 5 mm speed 5 mm/s\n", False),  # ends when the move is done
])
def test_a_subtask_with_no_until_guard_is_warned_about(steps: str, warns: bool) -> None:
    text = BASE.replace("task t\n", "task t\n" + steps)
    found = [w for w in warned(text) if "no 'until' guard" in w[2]]
    assert bool(found) == warns, found
    if warns:
        line, column, message, note = found[0]
        kind = steps.split()[0]
        assert (line, column) == (line_of(text, "    " + kind), 5)
        assert message == f"{kind} has no 'until' guard, so it can only end by failing"
        assert "bolt_hand" in note or kind == "hold"  # the example names an arm (both: one)


def test_a_subtask_of_a_sequence_is_warned_about_unless_a_task_doing_it_terminates() -> None:
    seq = "sequence touch\n" + APPROACH
    text = BASE.replace("task t\n", seq + "task t\n    do touch\n")
    assert [m for m in messages(text) if "until" in m] == [
        "approach has no 'until' guard, so it can only end by failing"]
    ends = text.replace("    do touch\n", "    do touch\n    terminate on time > 3 s\n")
    assert not [m for m in messages(ends) if "until" in m]


@pytest.mark.parametrize(("learn", "warns"), [
    ("learn rule b rate 0.01 mm/N", True),
    ("learn rule b rate 0.01 mm/N gamma 0 N/mm^3", True),
    ("learn rule b rate 0.01 mm/N gamma 0.2 N/mm^3", False),
    ("learn rule a rate 0.01 mm/N", False),
])
def test_a_rule_b_without_its_anti_drift_gain_is_warned_about(learn: str, warns: bool) -> None:
    text = BASE.replace("learn rule a rate 0.01 mm/N", learn)
    found = [w for w in warned(text) if "rule b" in w[2]]
    assert bool(found) == warns, found
    if warns:
        assert found[0][:3] == (line_of(text, "    learn"), 16, "controller C learns by rule b "
                                "with no anti-drift gain, which is rule a")


def test_a_curriculum_with_no_stages_is_warned_about() -> None:
    assert not warned(BASE)
    text = BASE + "curriculum\n"
    assert warned(text) == [(line_of(text, "curriculum"), 1, "curriculum has no stages, so the "
                             "run practises the main task only", "add 'stage NAME: task T learn "
                             "C repeat N' lines, or remove it")]
    staged = text + "    stage s: task t learn C repeat 1\n"
    assert not warned(staged)


def test_a_warning_where_an_error_is_is_left_out() -> None:
    # the arity error and "never holds" were both printed at the same caret, and a task with
    # no subtasks was also "never runs"; a warning elsewhere in the file stays
    text = BASE.replace("task t\n", "task t\n    approach bolt_hand speed 5 mm/s\n"
                        "        until distance(bolt_hand, z) < -1 mm\n") + "task x\n"
    text = text.replace("input E:", "input Unused: force_error(bolt_hand, x) in [-1 N, 1 N] "
                        "granularity 3\n    terms N, Z, P\ninput E:")
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "w.skill")
    errors = {(d.line, d.column) for d in info.value.diagnostics}
    assert {(line_of(text, "        until"), 15), (line_of(text, "task x"), 6)} <= errors
    assert [(w.line, w.message) for w in info.value.warnings] == [
        (2, "input Unused is read by no controller")]


def test_a_mean_of_a_value_never_negative_warns_as_the_value_does() -> None:
    guard = "until mean |force(bolt_hand, x)| < -1 N within 0.1 s"
    text = with_guard(guard)
    ((line, column, message, note),) = warned(text)
    assert line == line_of(text, "        until mean") and column == 9 + guard.index("mean")
    assert message == ("mean |force(bolt_hand, x)| < -1 N never holds, so this guard never "
                       "fires") and "never negative" in note
    always = with_guard("until mean travel(bolt_hand) >= 0 mm within 0.1 s")
    assert messages(always) == ["mean travel(bolt_hand) >= 0 mm always holds, so this guard "
                                "fires as soon as its window is full"]
    assert warned(with_guard("until mean force(bolt_hand, z) < -1 N within 0.1 s")) == []
