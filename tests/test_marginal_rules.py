"""Marginal rules written with virtual terms (`IF E IS <lo> ...`): parse, compile, errors, show,
fmt, export round trip, and the digests of the shipped skills (saved vertex files need them)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from skilllang.cli import main
from skilllang.compile import SkillErrors, compile_file, compile_source
from skilllang.compile.digest import digest
from skilllang.compile.export import DECIMALS, export_skill
from skilllang.compile.show import scale_of
from skilllang.fuzzy import expand_marginal, save_vertices
from skilllang.syntax import ast, parse
from skilllang.syntax.fmt import format_skill

REPO = Path(__file__).resolve().parents[1]

# FzErr has one virtual term per side (order 3), Dist two (order 5): <lo2>, <lo1>, <hi1>, <hi2>
SKILL = """\
skill marginal
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos
input Dist: distance(nut_hand) in [250 mm, 550 mm] order 5 granularity 3
    terms Near, Mid, Far
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm, Big = 0.3 mm
controller ZCtl: MoveZ from FzErr, Dist
    IF FzErr IS Neg THEN MoveZ Down
    IF FzErr IS Pos THEN MoveZ Up
    IF FzErr IS <hi> THEN MoveZ Big  # every core term of Dist, none of its virtual ones
    IF FzErr IS <lo> AND Dist IS <hi2> THEN MoveZ Stay
task t
    approach bolt_hand speed 5 mm/s force z = -3 N using ZCtl
        until force(bolt_hand, z) < -2 N as contact
        until force(bolt_hand, z) <-1 N as touch
        until force(bolt_hand, z) >= 2 N as pushed
"""
VIRTUAL_RULES = ("    IF FzErr IS <hi> THEN MoveZ Big  # every core term of Dist, none of its "
                 "virtual ones\n", "    IF FzErr IS <lo> AND Dist IS <hi2> THEN MoveZ Stay\n")

# The digests (Program.source_hash) of the shipped skills, recorded before virtual terms could
# be written (screw_both's after the bolt-hand's cross-force controllers left its both-hands
# phases, hole_search's after its compliance across the bolt, its check going down and rule c,
# slot's after its guards read both hands, its first approach held them at 0 N and rule c; all
# computed with that code too): vertex files saved from these skills carry them, so a
# change of the compiler must never change them.
SHIPPED_DIGESTS = {
    # grind: since its contact asks both hands (vibration 0.025 deg: 3/8 -> 6/8 seeds, a squeeze
    # of the two hands' maps learned unequal was taken for the bar in free air), after its z
    # loops learning by rule c and its lost contact a mean over 0.1 s (was 41ca21cf...)
    "grind.skill": "eb668b573bc8fa10d38fc223c49406238438eb79dfb6b2fe527d39b6deb6e285",
    # hole_search: since its first contact is confirmed by the z loops holding the search's
    # force and its way down after a lift stops on the z loops taking back the feed (sensor
    # noise 2 N seeds 0-15: 5/16 -> 13/16, the contacts in free air), after its last search
    # waits 0.1 s for the hole and ends at a force across
    # once the ledge has gone 1 mm down (sensor noise 1.5 N seeds 16-23: 6/8 -> 8/8), after its
    # contact and hole-found guards asked the mean of the last cycles too
    # and its check going down both hands (sensor noise 1.5 N: 5/16 -> 16/16 seeds, the searches
    # had found the hole in a contact's bounce on the bolt's top), after the check across on
    # both hands' force with the same sign, the last search's drift guard, the catch's lift and
    # second search and the check across the bolt (was 5b145631..., b6b420a0..., 948cc8c4...)
    "hole_search.skill": "2e05e678c89fe0c152e4a0ddaeeca9a97970db066ecc2649ac380322be515c42",
    # screw: since RCtl learns with a dead zone of 0.02 N*m (a long practice wound the screw-in
    # back on the thread's friction: --practice 40 stopped too_slow at step 25) and its notch
    # is also the hand's descent into it (drift over 1.2 mm in 0.3 s, or over 2 mm) with the
    # jump's mean over -1.3 N (sensor noise 2 N: 22/24 -> 24/24 seeds, the jump had fired on
    # noise), after its spirals reach 12 mm (a 0.3 deg tracking error:
    # 7/8 -> 8/8 seeds), after they reached 10 mm (a 4.5 mm grasp offset: 6/8 -> 8/8 seeds), after
    # small_turns holding its contacts with ZSeek, ZCtl's written map never learned
    # (with the ZCtl learned under vibration its spiral missed the hole: vibration 0.1 deg
    # 6/8 -> 8/8 seeds), after the notch's impulse over 0.12 s, a vibration period
    # (was cc1d9f6d..., 50e162fc..., dc9f8a95...)
    "screw.skill": "19047eaeb53be711ad0ec2c3c613a890c4eeb468ad760a855d9673fb46181c2f",
    # screw_both: since its spiral reaches 10 mm (a 5 mm block error: 5/8 -> 8/8 seeds), after
    # its notch search holding the contact with BoltZFind, BoltZ's written map never learned
    # (BoltZ learned under vibration drew the hand back from the notch's drop:
    # vibration 0.1 deg seed 1), after its spiral stopped on the bore's cross force only, and
    # BoltZ's learning bound 0.5 mm (was a430597f...: the old skill still hashes so, tested below)
    "screw_both.skill": "2b0e1ac8d9542f07837bfa7ded72889e54d50dc5db85ca1cd84cfd08ee985571",
    # slot: since its guards read means or held readings (1 N of sensor noise: 0/8 -> 8/8
    # seeds), after its search ended at a wall's push across the slot, backed off, came down
    # again and searched once more (seeds 9 and 21 drove the block into a wall, 3 N*m limit)
    "slot.skill": "80bd26fb979c4f695096de418e36e2762b388c0482ffbc2d758fcceb952b7448",
    # transport: since its stage repeats "until settled"
    "transport.skill": "ed8fd4bdca01328caf51e83e4af3c04988315aead56b2e47ea6c247f81da0228",
}


def without_virtual_rules(text: str) -> str:
    for line in VIRTUAL_RULES:
        assert line in text, line
        text = text.replace(line, "")
    return text


def rendered_error(text: str) -> list[str]:
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    return info.value.render().splitlines()


# ---- syntax ----------------------------------------------------------------------------------


def test_a_condition_may_name_a_virtual_term_and_guards_keep_their_comparisons() -> None:
    file = parse(SKILL, "m.skill")
    ctl = next(it for it in file.items if isinstance(it, ast.ControllerDecl))
    conds = [c for r in ctl.rules for c in r.conditions]
    assert [(c.term.text, c.virtual) for c in conds] == [
        ("Neg", False), ("Pos", False), ("<hi>", True), ("<lo>", True), ("<hi2>", True)]
    hi2 = conds[-1].term.span
    assert (hi2.line, hi2.column, hi2.end_column) == (12, 34, 39)  # positions for errors
    task = next(it for it in file.items if isinstance(it, ast.TaskDecl))
    phase = task.steps[0]
    assert isinstance(phase, ast.PhaseDecl)
    ops = [(g.cond.op, g.cond.value.value) for g in phase.guards
           if isinstance(g.cond, ast.Threshold)]
    assert ops == [("<", -2.0), ("<", -1.0), (">=", 2.0)]


def test_a_virtual_term_is_only_accepted_where_a_term_name_is() -> None:
    for text, where in [("controller C: M from I\n  IF I IS A THEN M <lo>\n", "t.skill:2:20:"),
                        ("controller C: M from I\n  IF <lo> IS A THEN M X\n", "t.skill:2:6:"),
                        ("controller C: M from I\n  IF I IS <mid> THEN M X\n", "t.skill:2:11:")]:
        with pytest.raises(SkillErrors) as info:
            parse(text, "t.skill")
        lines = info.value.render().splitlines()
        assert lines[0].startswith(where), lines
        assert lines[2].strip() == "^"
    with pytest.raises(SkillErrors) as info:
        parse("controller C: M from I\n  IF I IS <mid> THEN M X\n", "t.skill")
    lines = info.value.render().splitlines()
    assert lines[3].strip() == "expected a name or a virtual term such as <lo> or <hi>"


# ---- compile ---------------------------------------------------------------------------------


def test_virtual_terms_set_exactly_their_marginal_vertices() -> None:
    spec = compile_source(SKILL, "m.skill").controllers["ZCtl"]
    v = spec.controller.vertices
    single = spec.output.singletons
    assert v.shape == (5, 7)  # 3 + 2 virtual, 3 + 4 virtual
    assert single["Big"] == pytest.approx(3e-4) and single["Up"] == pytest.approx(1e-4)
    # `IF FzErr IS <hi>` covers <hi> x every core term of Dist (basis 2..4), not <hi1>/<hi2>
    assert list(v[4, 2:5]) == [single["Big"]] * 3
    assert list(v[4, [0, 1, 5, 6]]) == [single["Up"]] * 4  # copies of (Pos, Near/Far)
    assert v[0, 6] == single["Stay"] == 0.0  # its copy would have been Down
    assert v[0, 5] == single["Down"] and v[3, 6] == single["Up"]
    assert spec.marginal_rules == {(4, 2), (4, 3), (4, 4), (0, 6)}
    assert spec.core_rules == {(1, 2), (1, 3), (1, 4), (3, 2), (3, 3), (3, 4)}
    assert spec.rule_singletons[(0, 6)] == "Stay" and spec.rule_singletons[(4, 3)] == "Big"
    # everything else is what the skill without the virtual rules compiles to
    plain = compile_source(without_virtual_rules(SKILL), "m.skill").controllers["ZCtl"]
    changed = {tuple(int(i) for i in ix) for ix in np.argwhere(plain.controller.vertices != v)}
    assert changed == {(4, 2), (4, 3), (4, 4), (0, 6)}
    parts = plain.controller.partitions
    core = plain.controller.vertices[plain.controller.core_mask()].reshape(
        tuple(p.n_core for p in parts))
    assert np.array_equal(plain.controller.vertices, expand_marginal(core, parts))


def test_a_virtual_rule_conflicting_with_another_is_an_error() -> None:
    text = SKILL.replace("    IF FzErr IS <lo> AND", "    IF FzErr IS <hi> AND Dist IS Mid THEN "
                         "MoveZ Stay\n    IF FzErr IS <lo> AND")
    lines = rendered_error(text)
    assert lines[0] == ("t.skill:12:5: controller ZCtl: this rule gives Stay where the rule at "
                        "line 11 gives Big")


@pytest.mark.parametrize(("old", "new", "head", "term", "hint"), [
    ("Dist IS <hi2>", "Dist IS <hi>",
     "t.skill:12:34: '<hi>' is not a virtual term of input Dist (did you mean '<hi2>'?)",
     "<hi>", "its virtual terms: <lo2>, <lo1>, <hi1>, <hi2>"),
    ("FzErr IS <hi> THEN", "FzErr IS <lo2> THEN",
     "t.skill:11:17: '<lo2>' is not a virtual term of input FzErr (did you mean '<lo>'?)",
     "<lo2>", "its virtual terms: <lo>, <hi>"),
    ("granularity 3\n    terms Neg", "order 2 granularity 3\n    terms Neg",
     "t.skill:11:17: '<hi>' is not a virtual term of input FzErr",
     "<hi>", "an input of order 2 has no virtual terms; its terms: Neg, Zero, Pos"),
])
def test_a_virtual_term_the_input_does_not_have_is_an_error_at_its_position(
        old: str, new: str, head: str, term: str, hint: str) -> None:
    assert old in SKILL
    lines = rendered_error(SKILL.replace(old, new, 1))
    assert lines[0] == head, lines
    source, caret = lines[1], lines[2]
    assert source[caret.index("^"):].startswith(term)  # the caret under the virtual term
    assert lines[3].strip() == hint


def test_the_documented_error_holds() -> None:
    doc = (REPO / "docs" / "language.md").read_text(encoding="utf-8")
    block = re.search(r"  ```\n(  t\.skill:12:34: .*?)  ```", doc, re.S)
    assert block is not None
    documented = [line[2:] for line in block.group(1).rstrip("\n").split("\n")]
    assert rendered_error(SKILL.replace("Dist IS <hi2>", "Dist IS <hi>")) == documented


# ---- show, fmt -------------------------------------------------------------------------------


def test_show_marks_written_marginal_vertices_as_rules(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    skill = tmp_path / "m.skill"
    skill.write_text(SKILL)
    assert main(["show", str(skill)]) == 0
    out = capsys.readouterr().out
    assert "35 vertices, 10 of them set by the rules written" in out
    assert re.search(r"\n    <hi>\s+Mid\s+0\.3 mm \(Big\)\s+rule\n", out)
    assert re.search(r"\n    <lo>\s+<hi2>\s+0 mm \(Stay\)\s+rule\n", out)
    # not written: still generated, and named after the core vertex it copies
    assert re.search(r"\n    <hi>\s+<lo1>\s+0\.1 mm \(Up\)\s+marginal <- Pos, Near\n", out)
    assert re.search(r"\n    <lo>\s+<hi1>\s+-0\.1 mm \(Down\)\s+marginal <- Neg, Far\n", out)
    assert main(["check", str(skill)]) == 0
    assert "10 vertices set by rules" in capsys.readouterr().out


def test_fmt_prints_virtual_terms_canonically_and_idempotently() -> None:
    messy = (SKILL.replace("IF FzErr IS <hi> THEN MoveZ Big", "if  FzErr is <hi> then MoveZ IS Big")
             .replace("IF FzErr IS <lo> AND Dist", "IF FzErr IS <lo>\n and Dist"))
    formatted = format_skill(parse(messy, "m.skill"))
    assert "\n    IF FzErr IS <hi> THEN MoveZ Big  # every core term" in formatted
    assert "\n    IF FzErr IS <lo> AND Dist IS <hi2> THEN MoveZ Stay\n" in formatted
    assert format_skill(parse(formatted, "m.skill")) == formatted
    assert digest(compile_source(formatted, "m.skill")) == digest(compile_source(SKILL, "m.skill"))


# ---- digest ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SHIPPED_DIGESTS))
def test_shipped_skills_keep_their_digest(name: str) -> None:
    program = compile_file(REPO / "skills" / name)
    assert program.source_hash == SHIPPED_DIGESTS[name]
    for spec in program.controllers.values():
        assert not spec.marginal_rules  # they write no virtual terms
        assert "marginal_rules" not in digest(spec)  # so the new field stays out of the hash


def test_virtual_rules_are_part_of_the_digest() -> None:
    with_rules = compile_source(SKILL, "m.skill")
    plain = compile_source(without_virtual_rules(SKILL), "m.skill")
    assert with_rules.source_hash != plain.source_hash  # their vertex files are not swapped
    assert digest(with_rules.controllers["ZCtl"])["marginal_rules"] == [
        (0, 6), (4, 2), (4, 3), (4, 4)]


# ---- export ----------------------------------------------------------------------------------


def within_printed_precision(program, learned: dict[str, np.ndarray], text: str) -> None:
    """Every vertex, core and marginal, of the recompiled export matches the learned one."""
    exported = compile_source(text, "exported.skill")
    for name, spec in program.controllers.items():
        tol = 0.5 * 10.0**-DECIMALS * scale_of(spec.output.unit) * (1 + 1e-9)
        got = exported.controllers[name].controller.vertices
        assert np.max(np.abs(got - learned[name])) <= tol, name


def test_export_writes_learned_marginal_vertices_as_rules(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = REPO / "skills" / "screw.skill"
    program = compile_file(src)
    learned = {n: s.controller.vertices.copy() for n, s in program.controllers.items()}
    # XCtl as after a run: the core learned, its end terms a further 0.155 / 0.08 mm out
    x = learned["XCtl"]
    x[1:6] = np.array([-0.12, -0.031, 0.0004, 0.027, 0.11]) * 1e-3
    x[0], x[6] = x[1] - 0.155e-3, x[5] + 0.08e-3
    learned["ZCtl"][8] = learned["ZCtl"][7] + 0.3e-7  # 0.00003 mm, within tolerance: no rule
    # YCtl's Pos exports as 0.1100 mm (rounded by 0.00004): <hi>, 0.00004 mm beyond the learned
    # Pos, is within tolerance of it but not of its exported copy, so it needs a rule
    y = learned["YCtl"]
    y[1:6] = np.array([-0.05, -0.01, 0.0, 0.01, 0.11004]) * 1e-3
    y[0], y[6] = y[1] + 0.3e-7, y[5] + 0.4e-7
    report = export_skill(parse(src.read_text(), str(src)), program, learned)
    assert report.marginal_rules == {"ZCtl": 0, "ZSeek": 0, "XCtl": 2, "YCtl": 1, "RCtl": 0}
    assert re.search(r"\n    IF FyErr IS <hi> THEN MoveY MoveY_L\d+\n", report.text)
    text = report.text
    assert re.search(r"\n    IF FxErr IS <lo> THEN MoveX MoveX_L\d+\n", text)
    assert re.search(r"\n    IF FxErr IS <hi> THEN MoveX MoveX_L\d+\n", text)
    assert "<lo>" not in text.split("controller ZCtl")[1].split("controller XCtl")[0]
    rules = [line.split(" THEN")[0].strip() for line in text.splitlines() if "THEN MoveX" in line]
    assert rules == [f"IF FxErr IS {t}" for t in
                     ("<lo>", "Neg", "SmallNeg", "Zero", "SmallPos", "Pos", "<hi>")]  # basis order
    within_printed_precision(program, learned, text)
    assert max(report.max_error.values()) <= 0.5 * 10.0**-DECIMALS * (1 + 1e-9)
    assert format_skill(parse(text, "exported.skill")) == text  # fmt-canonical
    # the CLI says how many marginal rules it wrote and how close every vertex is
    vfile = tmp_path / "v.json"
    save_vertices(vfile, program.source_hash, learned)
    out = tmp_path / "e.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert re.search(r"XCtl: 2 marginal rules, every vertex within [0-9.e-]+ mm of the learned",
                     err), err
    assert "ZCtl: 0 marginal rules" in err and "differ by up to" not in err


def test_export_round_trip_with_two_virtual_terms_per_side() -> None:
    program = compile_source(SKILL, "m.skill")
    spec = program.controllers["ZCtl"]
    rng = np.random.default_rng(3)
    learned = {"ZCtl": spec.controller.vertices + rng.normal(0.0, 0.05e-3, (5, 7))}
    report = export_skill(parse(SKILL, "m.skill"), program, learned)
    assert report.marginal_rules["ZCtl"] == 35 - 9  # every noisy marginal vertex
    assert "IF FzErr IS <hi> AND Dist IS <lo2> THEN" in report.text
    assert "IF FzErr IS <lo> AND Dist IS <hi1> THEN" in report.text
    within_printed_precision(program, learned, report.text)
    assert format_skill(parse(report.text, "e.skill")) == report.text


def test_the_learning_bound_is_all_that_changed_screw_boths_digest() -> None:
    """Without its `bound 0.5 mm` (and with its spiral of before, 5 mm in 40 s) screw_both hashes
    as before the bound existed: the compiler leaves an unset bound out of the digest, so vertex
    files of the other skills load."""
    for name, old in (("screw_both.skill",
                       "a430597f2613d5445f0aae5b11c21051a7b55c04d6fe7ef707a198f3a607cbe6"),):
        text = (REPO / "skills" / name).read_text()
        assert text.count(" bound 0.5 mm") == 1
        text = text.replace(" bound 0.5 mm", "")
        for now, before in ((" radius 10 mm pitch", " radius 5 mm pitch"),
                            ("fail after 110 s as hole_not", "fail after 40 s as hole_not")):
            assert text.count(now) == 1
            text = text.replace(now, before)
        assert compile_source(text, name).source_hash == old
