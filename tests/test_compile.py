"""Compiler tests: SI conversion, rule tables, marginal rules, tasks, and every semantic check."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from skilllang.compile import SkillErrors, compile_file, compile_source
from skilllang.compile.digest import digest
from skilllang.fuzzy import Partition
from skilllang.runtime.interpreter import describe_guard

REPO = Path(__file__).resolve().parents[1]
SKILLS = sorted((REPO / "skills").glob("*.skill"))

BASE = """\
skill base
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] order 3
    knots -10 N, -2 N, -0.5 N, 0.5 N, 2 N, 10 N
    terms Neg, SmallNeg, Zero, SmallPos, Pos
input Dist: distance(bolt_hand) in [300 mm, 500 mm] granularity 3
    terms Near, Mid, Far
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.2 mm, Slight = -0.05 mm, Stay = 0 mm, Up = 0.2 mm, Free = ?
output Turn: rotate(bolt_hand) in deg
    singletons Left = -0.5 deg, Right = 0.5 deg
input TzErr: torque_error(bolt_hand, z) in [-1 N*m, 1 N*m] granularity 2
    terms Neg, Pos
controller ZCtl: MoveZ from FzErr, Dist
    IF FzErr IS Neg AND Dist IS Near THEN MoveZ Down
    IF FzErr IS Pos THEN MoveZ Up
    IF FzErr IS Zero AND Dist IS Far THEN MoveZ IS Free
    learn rule c rate 0.01 mm/N halve every 2 steps min 0.001 mm/N oscillation rate 0.03 mm/N
        window 4 sign +
controller RCtl: Turn from TzErr
    IF TzErr IS Neg THEN Turn Left
    learn rule a rate 0.5 deg/(N*m)
task screw
    approach bolt_hand speed 5 mm/s force z = -3 N using ZCtl
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s
    spiral_search bolt_hand radius 3 mm pitch 0.5 mm speed 2 mm/s force z = -3 N using ZCtl
        until |force(bolt_hand, z)| < 0.5 N as hole
    notch_find bolt_hand speed 30 deg/s using ZCtl
        until impulse force(bolt_hand, z) > 1.5 N within 0.1 s as notch
    screw_in bolt_hand speed 60 deg/s force z = -4 N torque z = -0.1 N*m using ZCtl, RCtl
        regrasp margin 5 deg back 170 deg
    move both by x 10 mm, z -5 mm speed 10 mm/s in world
    rotate nut_hand by -90 deg speed 45 deg/s
    hold bolt_hand for 2 s
    open bolt_hand
    close bolt_hand
    wait for 0.5 s
    terminate on impulse |torque(bolt_hand, z)| > 0.3 N*m within 0.1 s as seated
task other
    hold bolt_hand for 1 s using ZCtl
curriculum
    stage one: task other learn ZCtl repeat 2
    stage two: task screw learn ZCtl, RCtl
main screw
"""


def errors(text: str) -> list[str]:
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    return [f"{d.line}:{d.column}: {d.message}" for d in info.value.diagnostics]


def one_error(text: str, pattern: str) -> str:
    found = errors(text)
    assert any(re.search(pattern, e) for e in found), found
    return next(e for e in found if re.search(pattern, e))


def mutate(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


@pytest.mark.parametrize("path", SKILLS, ids=lambda p: p.name)
def test_example_skills_compile(path: Path) -> None:
    program = compile_file(path)
    assert program.main_task in program.tasks
    assert program.controllers and program.tasks
    for spec in program.controllers.values():
        assert spec.controller.vertices.shape == tuple(p.n_basis for p in
                                                       spec.controller.partitions)
        # at most a millimetre or a degree per 20 ms cycle
        limit = 0.001 if spec.output.motion == "translate" else math.radians(1)
        assert np.all(np.abs(spec.controller.vertices) <= limit)
    for stage in program.curriculum:
        assert stage.task in program.tasks
        assert all(program.controllers[c].learning for c in stage.learn)


def test_screw_skill_follows_the_paper() -> None:
    program = compile_file(REPO / "skills" / "screw.skill")
    screw = program.tasks["screw"]
    kinds = [p.kind for p in screw.phases]
    order = [kinds.index(k) for k in ("approach", "spiral_search", "notch_find", "screw_in")]
    assert order == sorted(order)  # section 5's sequence (tuning may add moves around it)
    assert screw.terminate and screw.terminate[0].kind == "impulse"
    assert screw.terminate[0].signal and screw.terminate[0].signal.kind == "torque"
    axes = {(c.output.motion, c.output.axis) for c in program.controllers.values()}
    assert axes == {("translate", "x"), ("translate", "y"), ("translate", "z"), ("rotate", "z")}
    assert len(program.curriculum) == 3


def test_si_conversion_and_phase_params() -> None:
    program = compile_source(BASE, "t.skill")
    phases = {p.name: p for p in program.tasks["screw"].phases}
    assert phases["approach"].params == {"speed": pytest.approx(0.005)}
    assert phases["approach"].desired_force == {("bolt_hand", "z"): -3.0}
    sp = phases["spiral_search"].params
    assert sp == {"radius": pytest.approx(0.003), "pitch": pytest.approx(0.0005),
                  "speed": pytest.approx(0.002)}
    assert phases["notch_find"].params["angular_speed"] == pytest.approx(math.radians(30))
    si = phases["screw_in"].params
    assert si["regrasp_margin"] == pytest.approx(math.radians(5))
    assert si["regrasp_back"] == pytest.approx(math.radians(170))
    assert phases["screw_in"].desired_torque == {("bolt_hand", "z"): pytest.approx(-0.1)}
    assert phases["screw_in"].controllers == ("ZCtl", "RCtl")
    mv = phases["move"]
    assert mv.arms == ("bolt_hand", "nut_hand") and mv.frame == "world"
    assert (mv.params["offset_x"], mv.params["offset_y"], mv.params["offset_z"]) == \
        pytest.approx((0.01, 0.0, -0.005))
    assert phases["rotate"].params["angle"] == pytest.approx(-math.pi / 2)
    assert phases["hold"].params == {"duration": 2.0}
    assert phases["wait"].arms == () and phases["wait"].params == {"duration": 0.5}
    contact, timeout = phases["approach"].guards
    assert (contact.kind, contact.op, contact.value, contact.label, contact.outcome) == \
        ("threshold", "<", -2.0, "contact", "done")
    assert contact.signal and contact.signal.label() == "force.bolt_hand.z"
    assert (timeout.kind, timeout.value, timeout.outcome) == ("timeout", 10.0, "fail")
    assert phases["spiral_search"].guards[0].op == "abs<"
    notch = phases["notch_find"].guards[0]
    assert (notch.kind, notch.op, notch.window) == ("impulse", ">", 0.1)
    (seated,) = program.tasks["screw"].terminate
    assert (seated.op, seated.label, seated.outcome) == ("abs>", "seated", "done")
    assert [(s.name, s.task, s.learn, s.repeat) for s in program.curriculum] == [
        ("one", "other", ("ZCtl",), 2), ("two", "screw", ("ZCtl", "RCtl"), 1)]
    assert not any(s.settle for s in program.curriculum)


def test_a_stage_can_repeat_until_settled_and_keeps_the_digest_of_one_that_cannot() -> None:
    """`repeat 4 until settled` compiles to settle=True (at most 4 steps); the flag stays out
    of the digest while False, so the skills written before it keep their hashes."""
    from skilllang.compile.digest import digest

    settling = compile_source(mutate("learn ZCtl repeat 2", "learn ZCtl repeat 4 until settled"),
                              "t.skill")
    stage = settling.curriculum[0]
    assert (stage.repeat, stage.settle) == (4, True)
    assert "settle" not in digest(compile_source(BASE, "t.skill").curriculum[0])
    assert digest(stage)["settle"] is True


def test_rule_table_core_zero_and_marginal_copies() -> None:
    spec = compile_source(BASE, "t.skill").controllers["ZCtl"]
    v = spec.controller.vertices
    parts = spec.controller.partitions
    assert v.shape == (7, 5)  # 5 + 2 virtual, 3 + 2 virtual
    # IF FzErr IS Neg AND Dist IS Near -> Down: core index (0, 0) -> basis (1, 1)
    assert v[1, 1] == pytest.approx(-0.0002)
    # `IF FzErr IS Pos` mentions no Dist: it covers every Dist term
    assert np.allclose(v[5, 1:4], 0.0002)
    # an unknown singleton (`?`) starts at zero; uncovered core combinations too
    assert v[3, 3] == 0.0 and v[2, 2] == 0.0
    # marginal vertices copy the nearest core neighbour
    assert v[0, 0] == v[1, 1] and v[6, 4] == v[5, 3] and v[0, 2] == v[1, 2]
    assert spec.core_rules == {(1, 1), (5, 1), (5, 2), (5, 3), (3, 3)}
    assert spec.rule_singletons[(3, 3)] == "Free"
    assert parts[0].n_core == 5 and parts[1] == Partition.uniform(0.3, 0.5, 3)
    rule = spec.learning
    assert rule is not None
    assert (rule.kind, rule.halve_every, rule.window, rule.sign) == ("c", 2, 4, 1.0)
    assert rule.rate == pytest.approx(1e-5) and rule.rate_min == pytest.approx(1e-6)
    assert rule.rate_osc == pytest.approx(3e-5)
    rot = compile_source(BASE, "t.skill").controllers["RCtl"].learning
    assert rot is not None and rot.rate == pytest.approx(math.radians(0.5))


def test_rule_b_gamma_in_si() -> None:
    text = mutate("learn rule a rate 0.5 deg/(N*m)", "learn rule a rate 0.5 deg/(N*m)")
    text = text.replace("window 4 sign +", "sign -").replace("learn rule c", "learn rule b")
    text = text.replace("oscillation rate 0.03 mm/N", "gamma 0.2 N/mm^3")
    rule = compile_source(text, "t.skill").controllers["ZCtl"].learning
    assert rule is not None and rule.kind == "b" and rule.sign == -1.0
    assert rule.gamma == pytest.approx(0.2e9)


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        ("terms Near, Mid, Far", "terms Near, Far", r"3 terms .* but 2 names"),
        ("-0.5 N, 0.5 N", "0.5 N, -0.5 N", r"knots must increase"),
        ("order 3", "order 1", r"order must be between 2"),
        ("[300 mm, 500 mm]", "[500 mm, 300 mm]", r"empty universe"),
        ("[300 mm, 500 mm]", "[300 N, 500 N]", r"N is a force .* expected a length"),
        ("IF FzErr IS Pos THEN", "IF Dist2 IS Pos THEN", r"ZCtl has no input 'Dist2'"),
        ("IF TzErr IS Neg THEN Turn Left", "IF TzErr IS Neg THEN Turn Down",
         r"'Down' is not a singleton of output Turn"),
        ("IF TzErr IS Neg THEN Turn Left", "IF TzErr IS Neg THEN MoveZ Down",
         r"RCtl drives Turn, not MoveZ"),
        ("IF FzErr IS Pos THEN", "IF FzErr IS Huge THEN", r"'Huge' is not a term of input FzErr"),
        ("speed 5 mm/s", "speed 5 N", r"approach speed: N is a force"),
        ("speed 30 deg/s", "speed 30 mm/s", r"notch_find speed: mm/s is a speed"),
        ("radius 3 mm", "radius 3", r"needs a unit"),
        ("rate 0.01 mm/N", "rate 0.01 deg/N", r"learning rate"),
        ("rate 0.5 deg/(N*m)", "rate 0.5 mm/N", r"learning rate"),
        ("force(bolt_hand, z) < -2 N", "forse(bolt_hand, z) < -2 N", r"unknown signal 'forse'"),
        ("force(bolt_hand, z) < -2 N", "force(bolt_hand, z) < -2 mm", r"mm is a length"),
        ("force(bolt_hand, z) < -2 N", "force(left_hand, z) < -2 N", r"unknown arm 'left_hand'"),
        ("force(bolt_hand, z) < -2 N", "force(bolt_hand, w) < -2 N", r"unknown axis 'w'"),
        ("force(bolt_hand, z) < -2 N", "distance(bolt_hand, z) < -2 N", r"takes an arm only"),
        ("within 0.1 s as notch", "within 0.1 mm as notch", r"impulse window"),
        ("using ZCtl, RCtl", "using ZCtl, QCtl", r"undefined controller 'QCtl'"),
        ("main screw", "main nope", r"undefined task 'nope'"),
        ("task other", "task screw", r"duplicate task 'screw'"),
        ("input TzErr", "input FzErr", r"duplicate variable 'FzErr'"),
        ("Free = ?", "Free = ?, Up = 1 mm", r"duplicate singleton of MoveZ 'Up'"),
        ("stage two: task screw", "stage two: task nowhere", r"undefined task 'nowhere'"),
        ("learn ZCtl, RCtl", "learn ZCtl, MissingCtl", r"undefined controller 'MissingCtl'"),
        ("open bolt_hand", "open", r"open: which arm"),
        ("wait for 0.5 s", "wait", r"wait needs 'for'"),
        ("wait for 0.5 s", "wait bolt_hand for 0.5 s", r"wait takes no arm"),
        ("hold bolt_hand for 2 s", "hold bolt_hand for 2 s radius 3 mm", r"hold takes no 'radius'"),
        ("learn rule a", "learn rule d", r"unknown learning rule 'd'"),
        ("learn rule a rate 0.5 deg/(N*m)", "learn rule a rate 0.5 deg/(N*m) window 3",
         r"'window' applies to learning rule c only"),
        ("window 4 sign +", "window 4 sign + bound 0.1 mm",
         r"controller ZCtl: learning bound is below the written singleton 'Down' of 'MoveZ'"),
        ("window 4 sign +", "window 4 sign + bound 0 mm", r"learning bound must be positive"),
        ("window 4 sign +", "window 4 sign + bound 1 deg", r"learning bound: deg is an angle"),
        ("window 4 sign +", "window 4 sign + leak 1.5",
         r"^18:30: learning leak must be a fraction"),
        ("window 4 sign +", "window 4 sign + leak 0", r"learning leak must be a fraction"),
        ("window 4 sign +", "window 4 sign + leak 0.02 mm",
         r"^18:35: learning leak: 0.02 takes no unit"),
        ("window 4 sign +", "window 4 sign + deadzone 0 N", r"learning dead zone must be positive"),
        ("window 4 sign +", "window 4 sign + leak 0.02 per 1 mm",
         r"^18:41: learning leak's error: mm is a length"),
        ("window 4 sign +", "window 4 sign + leak 0.02 per 0 N",
         r"the learning leak's error must be positive"),
        ("window 4 sign +", "window 4 sign + deadzone 1 mm",
         r"learning dead zone: mm is a length .*expected a force"),
        ("learn rule a rate 0.5 deg/(N*m)", "learn rule a rate 0.5 deg/(N*m) deadzone 1 N",
         r"learning dead zone: N is a force .*expected a torque"),
        ("window 4 sign +", "window 4 sign + leak 0.02 leak 0.03",
         r"learning option 'leak' given twice"),
        ("IF FzErr IS Zero AND Dist IS Far THEN MoveZ IS Free",
         "IF FzErr IS Pos AND Dist IS Far THEN MoveZ Stay", r"gives Stay where the rule at line"),
        ("regrasp margin 5 deg", "regrasp margin 5 kg", r"unknown unit 'kg'"),
        ("granularity 3", "granularity 1e400", r"granularity must be between 2 and 64, got 1e400"),
        ("granularity 3", "granularity 2.5", r"granularity must be a whole number, got 2.5"),
        ("learn ZCtl repeat 2", "learn ZCtl repeat 1e400 until settled",
         r"stage one: repeat must be between 1 and 100000, got 1e400"),
        ("radius 3 mm", "radius 1e400 mm", r"out of range"),
        ("translate(bolt_hand, z) in mm", "translate(bolt_hand, z) in deg", r"translate needs"),
        ("from FzErr, Dist", "from FzErr, Dist, FzErr", r"'from' names 'FzErr' twice"),
        ("controller ZCtl: MoveZ", "controller ZCtl: FzErr", r"undefined output 'FzErr'"),
        ("learn ZCtl repeat 2", "learn ZCtl repeat 0",
         r"repeat must be between 1"),
        ("learn ZCtl repeat 2", "learn ZCtl repeat 1 until settled",
         r"stage one: 'repeat 1 until settled' runs at most once, so nothing can settle"),
        ("learn rule a rate 0.5 deg/(N*m)", "learn rule b rate 0.5 deg/(N*m) gamma -0.2 N*m/mm^3",
         r"anti-drift gamma must not be negative"),
        ("min 0.001 mm/N", "min 0.05 mm/N", r"learning min must not exceed the rate"),
        ("fail after 10 s", "fail after 0 s", r"a time-out must be longer than 0 s"),
        ("fail after 10 s", "fail after -10 s", r"a time-out must be longer than 0 s"),
        ("fail after 10 s", "fail after 1e6 s", r"a time-out .* at most 3600 s"),
        ("wait for 0.5 s", "wait for 1e300 s", r"wait: the duration .* at most 3600 s"),
        ("hold bolt_hand for 2 s", "hold bolt_hand for 3601 s", r"at most 3600 s"),
        ("regrasp margin 5 deg", "regrasp margin -5 deg", r"regrasp margin must be positive"),
        ("back 170 deg", "back -170 deg", r"regrasp back turn must be positive"),
        ("force(bolt_hand, z) < -2 N", "force(bolt_hand, z) < -2 mm",
         r"guard on force\(bolt_hand, z\): mm is a length"),
        ("from FzErr, Dist", "from FzErr, MoveZ", r"undefined input 'MoveZ' \(it is an output\)"),
        ("in [300 mm, 500 mm]", "in [500 mm, 300 mm]", r"empty universe \[500 mm, 300 mm\]"),
        ("< -2 N as contact", "< -2 N for 0 s as contact", r"'for' duration must be longer"),
        ("< -2 N as contact", "< -2 N for 1e300 s as contact", r"and at most 3600 s"),
        ("within 0.1 s as notch", "within 1e300 s as notch", r"impulse window .* at most 3600"),
        ("rate 0.01 mm/N", "rate 0.01 mm/N^99999999999999999999", r"power .* is out of range"),
        ("rate 0.01 mm/N", "rate 0.01 " + "*".join(["mm^6"] * 20) + "/N",
         r"scale is out of range"),
        ("screw_in bolt_hand speed 60 deg/s", "screw_in bolt_hand speed 60 deg/s pitch -3 mm",
         r"thread pitch must be positive"),
        ("screw_in bolt_hand speed 60 deg/s", "screw_in bolt_hand speed 60 deg/s pitch 3 N",
         r"thread pitch: N is a force"),
        ("< -2 N as contact", "< -2 N for 2 mm as contact", r"guard duration: mm is a length"),
    ],
)
def test_semantic_errors(old: str, new: str, pattern: str) -> None:
    one_error(mutate(old, new), pattern)


@pytest.mark.parametrize(("old", "new", "message"), [
    ("using ZCtl, RCtl", "using ZCtl, RCtl, ZCtl", "screw_in: 'using' names 'ZCtl' twice"),
    ("learn ZCtl, RCtl", "learn ZCtl, RCtl, ZCtl", "stage two: 'learn' names 'ZCtl' twice"),
    ("from FzErr, Dist", "from FzErr, Dist, FzErr", "controller ZCtl: 'from' names 'FzErr' twice"),
    ("terms Neg, Pos", "terms Neg, Neg",
     "duplicate term of TzErr 'Neg' (first defined at column 11 of this line)"),
])
def test_a_name_given_twice_says_where_without_calling_a_use_a_definition(
        old: str, new: str, message: str) -> None:
    """`using ZCtl, ZCtl` was `duplicate controller in 'screw_in' 'ZCtl' (first defined at line
    N)`: N the line of the `using`, where ZCtl is not defined; and a repeat on the line of the
    first said `first defined at line N` of the line it is on."""
    assert any(e.endswith(f": {message}") for e in errors(mutate(old, new))), errors(
        mutate(old, new))


def test_a_threshold_held_for_a_duration() -> None:
    program = compile_source(BASE.replace("< -2 N as contact", "< -2 N for 0.1 s as contact"),
                             "t.skill")
    guard = program.tasks["screw"].phases[0].guards[0]
    assert (guard.kind, guard.label, guard.value) == ("threshold", "contact", pytest.approx(-2.0))
    assert guard.window == pytest.approx(0.1)
    plain = compile_source(BASE, "t.skill").tasks["screw"].phases[0].guards[0]
    assert plain.window == 0.0


def test_a_controller_without_learning_cannot_learn_in_a_stage() -> None:
    text = mutate("    learn rule a rate 0.5 deg/(N*m)\n", "")
    one_error(text, r"RCtl has no learn clause")


def test_all_errors_in_one_pass_sorted_by_position() -> None:
    text = (BASE.replace("terms Near, Mid, Far", "terms Near, Far")
            .replace("speed 5 mm/s", "speed 5 N")
            .replace("main screw", "main nope")
            .replace("IF TzErr IS Neg THEN Turn Left", "IF TzErr IS Neg THEN Turn Down"))
    found = errors(text)
    for expected in ("input Dist has 3 terms in its partition, but 2 names are given",
                     "'Down' is not a singleton of output Turn",
                     "approach speed: N is a force (N), expected a speed (mm/s)",
                     "main: undefined task 'nope'"):
        assert sum(expected in e for e in found) == 1, (expected, found)
    positions = [tuple(int(n) for n in e.split(":")[:2]) for e in found]
    assert positions == sorted(positions)
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    rendered = info.value.render().splitlines()
    assert all(re.match(r"^t\.skill:\d+:\d+: ", line) for line in rendered
               if not line.startswith(" "))


def test_a_variable_with_errors_does_not_hide_the_errors_of_the_rules_that_use_it() -> None:
    # the output's singleton has a wrong unit and the input an empty universe: both variables
    # fail, yet the rules naming a term and a singleton that do not exist are still reported
    text = (BASE.replace("Up = 0.2 mm", "Up = 0.2 N")
            .replace("in [300 mm, 500 mm]", "in [500 mm, 300 mm]")
            .replace("IF FzErr IS Pos THEN MoveZ Up", "IF FzErr IS Plus THEN MoveZ Upp")
            .replace("Dist IS Far THEN", "Dist IS Farr THEN"))
    found = errors(text)
    for pattern in (r"singleton Up: N is a force", r"input Dist: empty universe",
                    r"'Plus' is not a term of input FzErr", r"'Upp' is not a singleton of output "
                    r"MoveZ", r"'Farr' is not a term of input Dist"):
        assert any(re.search(pattern, e) for e in found), (pattern, found)
    # the correct rule of the same controller (line 14) gives no error
    assert BASE.splitlines()[13].strip().startswith("IF FzErr IS Neg AND Dist IS Near")
    assert not any(e.startswith("14:") for e in found), found


def test_an_output_with_errors_still_gives_its_learning_rate_the_right_unit() -> None:
    # Turn rotates: its rate in deg/(N*m) stays right although a singleton of Turn is wrong
    found = errors(BASE.replace("Left = -0.5 deg", "Left = -0.5 mm"))
    assert len(found) == 1 and "singleton Left: mm is a length" in found[0], found
    found = errors(BASE.replace("Left = -0.5 deg", "Left = -0.5 mm")
                   .replace("rate 0.5 deg/(N*m)", "rate 0.5 mm/N"))
    assert any("learning rate: mm/N" in e for e in found), found


def test_a_rate_of_the_other_motion_says_which_motion_the_output_has() -> None:
    """`rate 0.5 mm/N` on a rotation: the message must not read 'mm/N is a learning rate in
    mm/N', and the hint says why the rotation's unit is another."""
    with pytest.raises(SkillErrors) as info:
        compile_source(mutate("rate 0.5 deg/(N*m)", "rate 0.5 mm/N"), "t.skill")
    (d,) = info.value.diagnostics
    assert d.message == ("learning rate: mm/N is a translation's learning rate (mm/N), expected "
                         "a rotation's learning rate (deg/(N*m))")
    assert d.note == ("the output rotates, so the controller learns from the torque error: a "
                      "rate is deg of correction per N*m of error")
    with pytest.raises(SkillErrors) as info:
        compile_source(mutate("min 0.001 mm/N", "min 0.001 mm"), "t.skill")
    (d,) = info.value.diagnostics
    assert d.note.startswith("the output translates, so the controller learns from the force")


def test_every_error_of_one_input_is_reported() -> None:
    # an empty universe and two knots out of order: all three, not only the first
    text = BASE.replace("in [-10 N, 10 N] order 3\n    knots -10 N, -2 N, -0.5 N, 0.5 N, 2 N, 10 N",
                        "in [10 N, -10 N] order 3\n    knots -10 N, -2 N, -3 N, 0.5 N, 0.2 N, 10 N")
    found = errors(text)
    for pattern in (r"empty universe \[10 N, -10 N\]", r"knots must increase, -3 N does not",
                    r"knots must increase, 0.2 N does not"):
        assert any(re.search(pattern, e) for e in found), (pattern, found)
    # five knot intervals give the five core terms named: no count error on top
    assert not any("terms in its partition" in e for e in found), found
    # a granularity fixes the term count whatever the (bad) order
    found = errors(BASE.replace("granularity 3\n    terms Near, Mid, Far",
                                "order 1 granularity 3\n    terms Near, Far"))
    assert any("order must be between 2" in e for e in found), found
    assert any("Dist has 3 terms in its partition, but 2 names are given" in e for e in found)


def test_the_errors_inside_a_duplicate_or_an_unresolved_controller_are_reported() -> None:
    dup = BASE.replace("controller RCtl: Turn from TzErr\n    IF TzErr IS Neg THEN Turn Left",
                       "controller RCtl: Turn from TzErr\n    IF TzErr IS Neg THEN Turn Left\n"
                       "controller ZCtl: Turn from TzErr\n    IF TzErr IS Nge THEN Turn Left")
    found = errors(dup)
    assert any("duplicate controller 'ZCtl'" in e for e in found), found
    assert any("'Nge' is not a term of input TzErr" in e for e in found), found
    # an undefined output: the rules' input terms are still checked, their output is not
    found = errors(BASE.replace("controller RCtl: Turn", "controller RCtl: Trun")
                   .replace("IF TzErr IS Neg THEN Turn Left", "IF TzErr IS Ngo THEN Turn Left"))
    assert any("undefined output 'Trun'" in e for e in found), found
    assert any("'Ngo' is not a term of input TzErr" in e for e in found), found
    assert not any("drives" in e for e in found), found
    # a name repeated and undefined is one error where it repeats, not two
    found = errors(BASE.replace("using ZCtl, RCtl", "using QCtl, QCtl"))
    at = [e.split(": ", 1)[0] for e in found]
    assert len(at) == len(set(at)), found


def test_huge_partitions_are_refused_not_allocated() -> None:
    # 60 terms of order 6 on one input of a two-input controller are big but allowed ...
    text = mutate("granularity 3", "granularity 60").replace(
        "terms Near, Mid, Far", "terms Near, Mid, Far, " + ", ".join(f"T{i}" for i in range(57)))
    text = text.replace("Dist: distance(bolt_hand) in [300 mm, 500 mm] granularity 60",
                        "Dist: distance(bolt_hand) in [300 mm, 500 mm] order 6 granularity 60")
    big_but_fine = compile_source(text, "t.skill")
    assert big_but_fine.controllers["ZCtl"].controller.partitions[1].order == 6
    # ... and an undefined input beside it is that error alone, not a size error
    found = errors(text.replace("from FzErr, Dist", "from FzErr, Dist, Dist2"))
    assert len(found) == 1 and "undefined input 'Dist2'" in found[0], found
    big = "\n".join([
        "input A: force(bolt_hand, x) in [-1 N, 1 N] granularity 60",
        "    terms " + ", ".join(f"T{i}" for i in range(60)),
        "input B: force(bolt_hand, y) in [-1 N, 1 N] granularity 60",
        "    terms " + ", ".join(f"T{i}" for i in range(60)),
        "input C: force(bolt_hand, z) in [-1 N, 1 N] granularity 60",
        "    terms " + ", ".join(f"T{i}" for i in range(60)),
        "output M: translate(bolt_hand, z) in mm",
        "controller Big: M from A, B, C",
        "task t",
        "    hold bolt_hand for 1 s using Big",
    ])
    assert any("vertices (at most" in e for e in errors(big))
    # six inputs of 64 terms and one rule naming one of them: the rule covers 64^5 core
    # combinations, which must not be listed before the size check refuses the controller
    six = [f"input E{j}: force(bolt_hand, x) in [-1 N, 1 N] granularity 64\n    terms "
           + ", ".join(f"T{i}" for i in range(64)) for j in range(6)]
    huge = "\n".join([*six, "output M: translate(bolt_hand, z) in mm", "    singletons A = 1 mm",
                      "controller C: M from " + ", ".join(f"E{j}" for j in range(6)),
                      "    IF E0 IS T0 THEN M A", "task t", "    hold bolt_hand for 1 s using C"])
    found = errors(huge)  # before the fix: 1e9 tuples, a MemoryError or many GB
    assert any("would have 82653950016 vertices" in e for e in found), found


def test_missing_main_with_several_tasks() -> None:
    one_error(BASE.replace("main screw\n", ""), r"which task is the main one")
    program = compile_source("task only\n    wait for 1 s\n", "only.skill")
    assert program.main_task == "only" and program.name == "only"


def test_near_misses_are_suggested() -> None:
    assert "did you mean 'SmallPos'" in one_error(
        mutate("IF FzErr IS Pos THEN", "IF FzErr IS SmalPos THEN"), r"not a term")
    assert "did you mean 'ZCtl'" in one_error(mutate("using ZCtl, RCtl", "using ZCtll, RCtl"),
                                              r"undefined controller")
    assert "did you mean 'force'" in one_error(
        mutate("force(bolt_hand, z) < -2 N", "forse(bolt_hand, z) < -2 N"), r"unknown signal")
    assert "did you mean 'bolt_hand'" in one_error(mutate("open bolt_hand", "open bolt_hnd"),
                                                   r"unknown arm")


def test_a_name_that_differs_only_in_case_is_suggested() -> None:
    """Names are case-sensitive; `fzerr` for `FzErr` is not close enough for difflib."""
    assert "did you mean 'FzErr'" in one_error(
        mutate("IF FzErr IS Pos THEN", "IF fzerr IS Pos THEN"), r"has no input 'fzerr'")
    assert "did you mean 'Zero'" in one_error(
        mutate("IF FzErr IS Pos THEN", "IF FzErr IS zero THEN"), r"not a term")
    assert "did you mean 'ZCtl'" in one_error(
        mutate("using ZCtl, RCtl", "using zctl, RCtl"), r"undefined controller 'zctl'")


@pytest.mark.parametrize(("old", "new", "message", "note"), [
    ("using ZCtl, RCtl", "using MoveZ, RCtl", "'MoveZ' is an output, not a controller",
     "the controller that drives it is ZCtl: name that"),
    ("using ZCtl, RCtl", "using ZCtl, TzErr", "'TzErr' is an input, not a controller",
     "the controller that reads it is RCtl: name that"),
    ("learn ZCtl, RCtl", "learn ZCtl, Turn", "stage two: 'Turn' is an output, not a controller",
     "the controller that drives it is RCtl: name that"),
    ("main screw", "main ZCtl", "main: 'ZCtl' is a controller, not a task", ""),
    ("task other learn", "task RCtl learn", "stage one: 'RCtl' is a controller, not a task", ""),
    ("using ZCtl, RCtl", "using other, RCtl", "'other' is a task, not a controller", ""),
])
def test_a_name_of_another_kind_says_what_it_is(old: str, new: str, message: str,
                                                 note: str) -> None:
    """`using MoveZ` (the output, not its controller) is not a misspelling: say what it is."""
    with pytest.raises(SkillErrors) as info:
        compile_source(mutate(old, new), "t.skill")
    found = [(d.message, d.note) for d in info.value.diagnostics]
    assert (message, note) in found, found


def test_a_rule_on_a_declared_input_its_controller_does_not_read() -> None:
    """TzErr is declared, but ZCtl does not read it: no 'did you mean FzErr', but the 'from'
    to write."""
    with pytest.raises(SkillErrors) as info:
        compile_source(mutate("IF FzErr IS Pos THEN", "IF TzErr IS Pos THEN"), "t.skill")
    (d,) = info.value.diagnostics
    assert d.message == "controller ZCtl does not read input TzErr"
    assert d.note == ("add it after 'from' to write rules on it: 'controller ZCtl: MoveZ from "
                      "FzErr, Dist, TzErr'")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("until force(bolt_hand, z) < -2 N", "until force(bolt_hand) < -2 N",
     "signal force takes an arm and an axis, got 1 argument"),
    ("until force(bolt_hand, z) < -2 N", "until distance(bolt_hand, z) < 2 mm",
     "signal distance takes an arm only, got 2 arguments"),
    ("until force(bolt_hand, z) < -2 N", "until time(bolt_hand) > 2 s",
     "signal time takes no arm or axis, got 1 argument"),
])
def test_a_signal_with_the_wrong_arguments_says_which_it_takes(old: str, new: str,
                                                                message: str) -> None:
    assert one_error(mutate(old, new), "signal").endswith(message)


def test_an_output_and_input_written_the_wrong_way_round_are_two_errors_of_that_line() -> None:
    """`RCtl: TzErr from Turn`: the two names of the 'from' line, with the line to write; not
    also one error per rule for naming TzErr, which the controller now 'does not read'."""
    text = mutate("controller RCtl: Turn from TzErr", "controller RCtl: TzErr from Turn")
    with pytest.raises(SkillErrors) as info:
        compile_source(text, "t.skill")
    found = [(d.message, d.note) for d in info.value.diagnostics]
    assert found == [
        ("controller RCtl: undefined output 'TzErr' (it is an input)",
         "the output comes first: 'controller RCtl: Turn from TzErr'"),
        ("controller RCtl: undefined input 'Turn' (it is an output)", ""),
    ], found


def test_a_singleton_of_another_output_is_named_as_such() -> None:
    with pytest.raises(SkillErrors) as info:
        compile_source(mutate("THEN MoveZ Up", "THEN MoveZ Left"), "t.skill")
    (d,) = info.value.diagnostics
    assert d.message == "'Left' is not a singleton of output MoveZ"
    assert d.note.endswith("(Left is one of Turn: declare one for MoveZ too)"), d.note


def test_a_variable_no_controller_uses_named_as_a_controller() -> None:
    text = mutate("controller RCtl: Turn from TzErr",
                  "output Spare: translate(nut_hand, x) in mm\ncontroller RCtl: Turn from TzErr")
    with pytest.raises(SkillErrors) as info:
        compile_source(text.replace("using ZCtl, RCtl", "using ZCtl, Spare"), "t.skill")
    d = next(d for d in info.value.diagnostics if "Spare" in d.message)
    assert d.message == "'Spare' is an output, not a controller"
    assert d.note.startswith("no controller uses it yet")


def test_two_controllers_on_one_axis_of_one_arm_are_refused() -> None:
    text = mutate("controller RCtl: Turn from TzErr", "controller Z2: MoveZ from TzErr\n"
                  "    IF TzErr IS Neg THEN MoveZ Down\ncontroller RCtl: Turn from TzErr")
    one_error(text.replace("using ZCtl, RCtl", "using ZCtl, Z2, RCtl"),
              r"ZCtl and Z2 both drive translate bolt_hand z")


def test_terms_and_singletons_cannot_be_named_like_rule_keywords() -> None:
    found = errors(BASE.replace("terms Near, Mid, Far", "terms Near, Is, Far")
                   .replace("Free = ?", "Then = ?").replace("MoveZ IS Free", "MoveZ Stay"))
    assert any("'Is' is a keyword of rules and cannot name a term" in e for e in found), found
    assert any("'Then' is a keyword of rules and cannot name a singleton" in e for e in found)


def test_a_task_declared_twice_is_one_error_not_also_a_missing_main() -> None:
    text = "skill dup\ntask t\n    wait for 1 s\ntask t\n    wait for 2 s\n"
    assert errors(text) == ["4:6: duplicate task 't' (first defined at line 2)"]


def test_a_controller_of_one_arm_in_a_phase_of_the_other_is_an_error() -> None:
    text = mutate("    hold bolt_hand for 1 s using ZCtl", "    hold nut_hand for 1 s using ZCtl")
    line = BASE.splitlines().index("    hold bolt_hand for 1 s using ZCtl") + 1
    assert one_error(text, r"ZCtl drives bolt_hand, but this hold moves nut_hand").startswith(
        f"{line}:33:")  # at the controller's name
    both = compile_source(text.replace("hold nut_hand for 1 s", "hold both for 1 s", 1), "t.skill")
    assert both.tasks["other"].phases[0].arms == ("bolt_hand", "nut_hand")  # both: allowed


def test_an_and_guard_compiles_to_one_guard_carrying_its_parts() -> None:
    text = BASE.replace("until force(bolt_hand, z) < -2 N as contact",
                        "until force(bolt_hand, z) < -2 N and |torque(bolt_hand, z)| < 0.1 N*m "
                        "for 0.1 s and after 2 s as contact")
    contact = compile_source(text, "t.skill").tasks["screw"].phases[0].guards[0]
    first, torque, late = contact.parts()
    assert (first.kind, first.op, first.value, first.also) == ("threshold", "<", -2.0,
                                                               (torque, late))
    assert (torque.kind, torque.op, torque.value, torque.window) == \
        ("threshold", "abs<", pytest.approx(0.1), pytest.approx(0.1))
    assert (late.kind, late.value) == ("timeout", 2.0)
    assert {(p.outcome, p.label) for p in contact.parts()} == {("done", "contact")}
    # as the skill writes it
    assert describe_guard(contact) == ("force(bolt_hand, z) < -2 N and |torque(bolt_hand, z)| < "
                                       "0.1 N*m for 0.1 s and time-out 2 s")
    # a guard without parts digests as before (saved vertex files keep their hash)
    plain = compile_source(BASE, "t.skill").tasks["screw"].phases[0].guards[0]
    assert "also" not in digest(plain) and len(digest(contact)["also"]) == 2


def test_every_part_of_an_and_guard_is_checked() -> None:
    text = BASE.replace("until force(bolt_hand, z) < -2 N as contact",
                        "until force(bolt_hand, z) < -2 N and force(bolt_hand, w) > 1 N "
                        "and after 2 mm as contact")
    found = errors(text)
    assert any("unknown axis 'w'" in e for e in found), found
    assert any("time-out: mm is a length" in e for e in found), found


def test_a_mean_guard_compiles_with_its_window_and_reads_as_written() -> None:
    text = BASE.replace("until impulse force(bolt_hand, z) > 1.5 N within 0.1 s as notch",
                        "until impulse force(bolt_hand, z) > 1.5 N within 0.1 s\n"
                        "            and mean force(bolt_hand, z) > -2 N within 0.12 s as notch")
    text = text.replace("until |force(bolt_hand, z)| < 0.5 N as hole",
                        "until mean |force(bolt_hand, z)| < 0.5 N within 0.1 s")
    phases = {p.name: p for p in compile_source(text, "t.skill").tasks["screw"].phases}
    notch = phases["notch_find"].guards[0]
    _, mean = notch.parts()
    assert (mean.kind, mean.op, mean.value, mean.window, mean.label) == \
        ("mean", ">", -2.0, pytest.approx(0.12), "notch")
    hole = phases["spiral_search"].guards[0]
    assert (hole.kind, hole.op, hole.label) == ("mean", "abs<", "mean")  # the default label
    assert describe_guard(notch) == ("impulse force(bolt_hand, z) > 1.5 N within 0.1 s and "
                                     "mean force(bolt_hand, z) > -2 N within 0.12 s")
    assert describe_guard(hole) == "mean |force(bolt_hand, z)| < 0.5 N within 0.1 s"
    # a different condition from a sustained threshold or an impulse: a different digest
    sustained = compile_source(text.replace("mean |force(bolt_hand, z)| < 0.5 N within 0.1 s",
                                            "|force(bolt_hand, z)| < 0.5 N for 0.1 s"), "t.skill")
    assert digest(sustained.tasks["screw"].phases[1].guards[0]) != digest(hole)


@pytest.mark.parametrize(("window", "message"), [
    ("0.1 mm", r"mean window: mm is a length"),
    ("0 s", r"the mean window must be longer than zero"),
    ("1e6 s", r"the mean window .* at most 3600 s"),
])
def test_a_mean_window_must_be_a_time_in_range(window: str, message: str) -> None:
    text = BASE.replace("until |force(bolt_hand, z)| < 0.5 N as hole",
                        f"until mean force(bolt_hand, z) > -1 N within {window} as hole")
    assert one_error(text, message)


def test_a_learning_bound_compiles_in_si_and_changes_the_hash_only_where_written():
    """`bound Q` compiles to LearningRule.bound in SI; a skill without it keeps its hash (the
    field is left out of the digest while None), one with it hashes differently."""
    plain = compile_source(BASE, "t.skill")
    assert plain.controllers["RCtl"].learning.bound is None
    bounded = compile_source(BASE.replace("learn rule a rate 0.5 deg/(N*m)",
                                          "learn rule a rate 0.5 deg/(N*m) bound 1 deg"),
                             "t.skill")
    assert bounded.controllers["RCtl"].learning.bound == pytest.approx(math.radians(1.0))
    assert bounded.source_hash != plain.source_hash
    assert "bound" not in str(digest(plain.controllers["RCtl"].learning))


def test_leak_and_dead_zone_compile_in_si_and_change_the_hash_only_where_written():
    """`leak S` is a bare fraction, `deadzone E` an error in N (or N*m for a rotation); a skill
    without them keeps its hash (left out of the digest while None)."""
    plain = compile_source(BASE, "t.skill")
    text = BASE.replace("window 4 sign +", "window 4 sign + leak 0.02 per 2 N deadzone 0.5 N")
    text = text.replace("learn rule a rate 0.5 deg/(N*m)",
                        "learn rule a rate 0.5 deg/(N*m) deadzone 0.1 N*m")
    program = compile_source(text, "t.skill")
    z, r = program.controllers["ZCtl"].learning, program.controllers["RCtl"].learning
    assert (z.leak, z.leak_per, z.deadzone) == (0.02, 2.0, 0.5)
    assert (r.leak, r.leak_per, r.deadzone) == (None, None, 0.1)
    assert program.source_hash != plain.source_hash
    digest_text = str(digest(plain.controllers["ZCtl"].learning))
    assert "leak" not in digest_text and "deadzone" not in digest_text
    assert compile_source(text.replace(" per 2 N", ""), "t.skill").source_hash != \
        program.source_hash


def test_a_law_going_on_from_saved_vertices_leaks_towards_the_written_map():
    """The runtime's learner leaks towards the skill's written vertices, not towards the saved
    ones a run starts from: from zeros, one cycle without error moves each vertex fired
    S * N_i of the way to its written value."""
    from skilllang.runtime.laws import FuzzyLaw

    spec = compile_source(BASE.replace("window 4 sign +", "window 4 sign + leak 0.5"),
                          "t.skill").controllers["ZCtl"]
    law = FuzzyLaw.from_spec(spec, np.zeros(spec.controller.shape))
    assert law.learner is not None
    x = [3.0, 0.42]  # FzErr between SmallPos and Pos: Up, 0.2 mm
    law.learner.update(x, 0.0)
    law.learner.update(x, 0.0)
    fired = law.controller.firing(x)
    expected = np.zeros(spec.controller.vertices.size)
    expected[fired.index] = 0.5 * fired.weight * spec.controller.vertices.ravel()[fired.index]
    assert np.abs(expected).max() > 1e-5
    np.testing.assert_allclose(law.controller.vertices.ravel(), expected, atol=1e-15)
