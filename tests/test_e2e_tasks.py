"""End-to-end: the two-arm skills of method.md section 6 on the real PyBullet cell."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from ground_truth import run_with_truth

from skilllang.cell import load_scenario
from skilllang.cli.run_commands import new_cell
from skilllang.compile import compile_file
from skilllang.record import Recorder, load_recording
from skilllang.runtime import RunOptions, fuzzy_laws, run_program

pytestmark = pytest.mark.slow  # end-to-end runs on the real cell: -m 'not slow' skips them

ROOT = Path(__file__).resolve().parent.parent


def run_skill(name: str, practice: int | None, scenario: str | Path | None = None,
              rrd: Path | None = None, learn: bool = True, main_only: bool = False,
              seed: int = 0):
    program = compile_file(ROOT / "skills" / f"{name}.skill")
    if main_only:
        program = dataclasses.replace(program, curriculum=())
    cell = new_cell()
    recorder = Recorder(rrd, {"skill": name}, arms=tuple(cell.arms)) if rrd else None
    try:
        return run_program(program, cell, load_scenario(scenario or program.scenario or name),
                           RunOptions(practice=practice, learn=learn, seed=seed),
                           fuzzy_laws(program),
                           recorder)
    finally:
        if recorder is not None:
            recorder.close()
        cell.close()


# seed 5 puts the bolt where the hole's corner rides over its edge: the search used to take
# that for the hole, with the bolt 4 mm off and the ledge still on its top (now the rim's drag
# across the bolt's edge ends the first search as `caught`, and the second finds the hole). On
# seed 21 the ledge fell into the hole in the main step with one hand reading the closed
# chain's shear (-0.26 N, under the -0.2 N the first guard asks of both): missed, the spiral
# dragged the hole's rim across the bolt to the bolt-hand's torque limit.
@pytest.mark.parametrize("seed", [0, 5, 21])
def test_hole_search_puts_the_hole_over_the_bolt_in_every_practice_step(tmp_path, seed) -> None:
    rrd = tmp_path / "hole.rrd"
    result = run_skill("hole_search", None, rrd=rrd, seed=seed)
    assert result.success, result.cause
    bolt = load_recording(rrd).transforms("parts/peg")[0].values[0]  # a static body
    for step in result.practice:
        labels = [e.label for e in step.events]
        # the first search ends at the hole or caught on the bolt's edge; after the lift (at
        # once if free) and the way down again (to a contact, or 4 mm on in the hole) the
        # second search finds the hole; the check across meets a wall on either side. The
        # contact is confirmed on the z loops' force first (on_bolt).
        assert labels[:2] == ["contact", "on_bolt"], labels
        assert labels[2] in ("hole_found", "caught"), labels
        assert labels[3:-2] in (["free", "contact", "hole_found"],
                                ["free", "in_hole", "hole_found"], ["contact", "hole_found"],
                                ["in_hole", "hole_found"]), labels
        assert labels[-2:] == ["at_bolt", "at_bolt"], labels
        t_contact, t_first = (e.time for e in step.events[1:3])
        # the ledge starts ~5 mm off the bolt: the spiral needs a while, not a contact bounce
        # (a catch can come at once: seed 5's ledge sinks onto the bolt's edge 0.3 s after it)
        assert step.events[-3].time - t_contact > 0.5  # the hole found
        if labels[2] == "hole_found":
            assert t_first - t_contact > 0.5
        # cell ground truth: the hole (the ledge's middle) round the bolt, within the clearance,
        # and the ledge 5 mm down over it (resting on the bolt's top it would be 10 mm above it)
        truth = step.diagnostics
        clearance = truth["scene.hole_half_side"] - truth["scene.peg_radius"]
        assert abs(truth["ledge.x"] - bolt[0]) < clearance + 1e-4
        assert abs(truth["ledge.y"] - bolt[1]) < clearance + 1e-4
        assert truth["ledge.z"] - truth["scene.peg_top"] < 0.006


# Seed 15 (and 24, 27 of the held-out seeds) passes the hole's corner over the bolt 2 mm off
# on both axes, 0.5 mm outside the clearance: the ledge sank onto the bolt's rounded edge, the
# spiral dragged it up that edge (16 N across) until it slipped and was thrown up off the bolt,
# both hands unloaded for a cycle, and the search took that for the hole: step 1 failed its
# check going down (`not_over_bolt`, the ledge on the bolt's top, 5.8/4.4 mm off). Now the
# force across ends the search as caught; lifted off and down again, the ledge goes onto the
# bolt in the second search.
@pytest.mark.parametrize("seed", [15])
def test_hole_search_lifts_a_hole_caught_on_the_bolts_edge_and_searches_again(seed) -> None:
    result, truths = run_with_truth("hole_search", seed)
    assert result.success, result.cause
    assert len(result.practice) == 4
    # cell ground truth of every step: the hole round the bolt and the ledge down over it
    assert all(t.done for t in truths), [t.why for t in truths]
    for step in result.practice:
        labels = [e.label for e in step.events]
        assert labels[:4] == ["contact", "on_bolt", "caught", "free"], labels
        assert labels[-3:] == ["hole_found", "at_bolt", "at_bolt"], labels
        # the search let go of the catch at 4 N across (the drag had reached 16 N)
        assert max(step.phases["spiral_search"].peaks()[a] for a in "xy") < 5.0


# Sensor noise 0.3 N, seed 4: in the main step's last search the ledge fell 3 mm into the hole
# with the nut-hand reading -0.3 to -0.8 N (the closed chain's shear and the noise), so the
# guard asking both hands over -0.45 N for 0.2 s missed it; the spiral dragged the hole's rim
# to the bolt-hand's torque limit with the ledge 11 mm down in the hole: a false failure. On the
# bolt's top the ledge cannot go down: both z loops' corrections 2 mm down now end the search.
# Since the tare averages the noise, the force guards catch seed 4's fall too; with them taken
# out of the last search, the drift alone must end it in the hole.
DRIFT_GUARD = "        until impulse drift(bolt_hand, z) > 2 mm within 0.5 s"
LAST_SEARCH_FORCE_GUARDS = (
    "        until force(bolt_hand, z) > -0.2 N and force(nut_hand, z) > -0.2 N\n"
    "            and time < 0.01 s as hole_found\n"
    "        until force(bolt_hand, z) > -0.2 N and force(nut_hand, z) > -0.2 N\n"
    "            and mean force(bolt_hand, z) > -0.4 N within 0.06 s\n"
    "            and mean force(nut_hand, z) > -0.4 N within 0.06 s and time > 0.1 s"
    " as hole_found\n"
    "        until mean force(bolt_hand, z) > -0.45 N within 0.2 s\n"
    "            and mean force(nut_hand, z) > -0.45 N within 0.2 s as hole_found\n"
    + DRIFT_GUARD)


def test_hole_search_takes_the_ledge_going_down_for_the_hole_under_sensor_noise(
        tmp_path) -> None:
    result, truths = run_with_truth("hole_search", 4, {"sensor_noise_n": 0.3})
    assert all(t.done for t in truths), [t.why for t in truths]
    assert result.success, result.cause
    text = (ROOT / "skills" / "hole_search.skill").read_text()
    assert text.count(LAST_SEARCH_FORCE_GUARDS) == 1
    drift_only = tmp_path / "hole_search.skill"
    drift_only.write_text(text.replace(LAST_SEARCH_FORCE_GUARDS, DRIFT_GUARD))
    result, (truth,) = run_with_truth(drift_only, 4, {"sensor_noise_n": 0.3}, practice=1)
    (step,) = result.practice
    assert truth.done, truth.why
    assert step.success, step.cause
    found = [e for e in step.events if e.label == "hole_found"]
    assert "impulse drift(bolt_hand, z) > 2 mm" in found[-1].message, found[-1].message


# Sensor noise 1 N, seed 5: the ledge comes down with the hole's corner over the bolt's edge.
# The contact bounced and the corner slid down that edge, both hands nearly unloaded for a few
# cycles, and one noisy cycle of both over -0.2 N ended the first search 0.08 s after the
# contact ("hole found"), the second search 0.12 s in the same way: the check going down met
# the bolt's top (`not_over_bolt`, the hole 2.1/2.1 mm off). Asking the mean of the last 0.06 s
# as well, the search goes on as without noise: caught on the edge, lifted, and the second
# search finds the hole.
def test_hole_search_does_not_take_the_contacts_bounce_for_the_hole_under_sensor_noise(
        ) -> None:
    result, (truth,) = run_with_truth("hole_search", 5, {"sensor_noise_n": 1.0}, practice=1)
    (step,) = result.practice
    assert truth.done, truth.why
    assert step.success, step.cause
    labels = [e.label for e in step.events]
    assert labels[:4] == ["contact", "on_bolt", "caught", "free"], labels
    assert step.events[2].time - step.events[1].time > 0.2  # not the bounce


# Sensor noise 1.5 N, seed 17: the first search caught the hole's corner on the bolt's edge,
# 2.3/2.3 mm off, and the second search came down at the same place. Its push from the
# approach's 0 N to -1.75 N slid the corner 0.1 mm down that edge, both hands unloaded for 3
# cycles: "hole found" 0.08 s after the contact, and the check going down met the top (step 1,
# `not_over_bolt`). The first guard now waits 0.1 s; the search goes on and finds the hole.
def test_hole_searchs_second_search_does_not_take_its_first_cycles_for_the_hole() -> None:
    result, truths = run_with_truth("hole_search", 17, {"sensor_noise_n": 1.5}, practice=2)
    assert all(t.done for t in truths), [t.why for t in truths]
    assert result.success, result.cause
    step = result.practice[1]
    labels = [e.label for e in step.events]
    assert labels[:5] == ["contact", "on_bolt", "caught", "free", "contact"], labels
    assert labels[5] == "hole_found", labels
    assert step.events[5].time - step.events[4].time > 0.1


# Sensor noise 1.5 N, seed 18, step 2: in the second search the ledge went 1.2 mm down into the
# hole's mouth and stopped on the bolt's rounded edge, the hole 0.17 mm outside the clearance
# with the nut-hand still loaded (the shear); the spiral dragged the hole's rim round the bolt,
# 11-14 N across, for 15 s to the bolt-hand's torque limit. A force across after 1 mm down now
# ends the search (`caught_in_hole`) and the check going down takes the ledge in. (Since the
# first contact is confirmed on the z loops' force, seed 18 goes other ways and seats without
# it: the test runs the skill without that approach, as the catch was found.)
HOLE_SEARCH_CONFIRM = (
    "    approach both speed 1 mm/s force z = -1.75 N using BoltZ, NutZ, BoltX, BoltY, NutX, NutY\n"
    "        until mean force(bolt_hand, z) < -1 N within 0.1 s\n"
    "            and mean force(nut_hand, z) < -1 N within 0.1 s as on_bolt\n"
    "        fail after 10 s as no_contact\n")


def test_hole_searchs_last_search_stops_at_the_rim_in_the_hole_instead_of_dragging_it(
        tmp_path) -> None:
    text = (ROOT / "skills" / "hole_search.skill").read_text()
    assert text.count(HOLE_SEARCH_CONFIRM) == 1
    unconfirmed = tmp_path / "hole_search.skill"
    unconfirmed.write_text(text.replace(HOLE_SEARCH_CONFIRM, ""))
    result, truths = run_with_truth(unconfirmed, 18, {"sensor_noise_n": 1.5}, practice=3)
    assert all(t.done for t in truths), [t.why for t in truths]
    assert result.success, result.cause
    step = result.practice[2]
    assert "caught_in_hole" in [e.label for e in step.events]
    assert step.sim_time_s < 16.0  # the drag had run to 22.6 s


# The default, seed 14, step 2: after a catch the way down stopped on a hole's corner on the
# bolt's edge (2.0/1.9 mm off), the z loops holding it at -0.4 to -0.8 N, under both force
# guards, for the 10 s of its time-out (`no_contact`). Both z loops taking back 2.5 of the 3 mm
# fed in 1.5 s is the ledge stopped too: the last search starts from there and finds the hole.
def test_hole_searchs_way_down_stops_where_the_z_loops_take_back_the_feed() -> None:
    result, truths = run_with_truth("hole_search", 14, practice=3)
    assert all(t.done for t in truths), [t.why for t in truths]
    assert result.success, result.cause
    stopped = [e for e in result.practice[2].events if e.label == "contact"
               and "impulse drift(bolt_hand, z) < -2.5 mm" in e.message]
    assert len(stopped) == 1, [e.message for e in result.practice[2].events]


def slot_start(seed: int) -> dict[str, float]:
    """The slot scene's ground truth at reset (the ledge's start pose)."""
    cell = new_cell()
    try:
        cell.reset(load_scenario("slot"), seed)
        return cell.diagnostics()
    finally:
        cell.close()


# The shipped scenario: the slot off its nominal place (seed 0: 1.6 mm, seed 6: 1.4 mm the other
# way), the arms' tracking offsets squeezing the ledge (seed 6: the most of seeds 0-7, 1.3 N
# RMS along sensor x in the spiral, while the offsets still came on after the tare), sensor
# gains, noise and offsets. On seed 0, with the contact
# read from the bolt-hand alone, the squeeze's jolt when the tracking offsets come on (-1.03 N)
# passed for the contact at once, and the block was pushed along the wall's top, 20 mm up, in
# a run that said it succeeded.
@pytest.mark.parametrize("seed", [0, 6])
def test_slot_insertion_finds_the_slot_and_pushes_the_block_along_it(seed) -> None:
    """The block lands on a wall, the spiral finds the gap, the block goes down to the slot's
    floor and 40 mm along it (cell ground truth)."""
    start = slot_start(seed)
    result = run_skill("slot", None, seed=seed)
    assert result.success, result.cause
    assert len(result.practice) == 3  # the curriculum's two steps, then the main task
    for step in result.practice:
        labels = [e.label for e in step.events]
        # the block dropped in clear of the walls: it does not back off (free), the second
        # approach goes on down without contact and the second search ends at once; then the
        # check across the slot: a wall on either side within the clearance
        assert labels == ["contact", "in_slot", "free", "in_slot", "in_slot", "bottom", "wall",
                          "wall"], labels
        assert "move" not in step.phases and "spiral_search_2" not in step.phases
        truth = step.diagnostics
        # down 20 mm to the walls' top and 30 mm between them, to the floor
        assert truth["ledge.z"] - start["ledge.z"] == pytest.approx(-0.050, abs=0.002)
        assert truth["ledge.x"] - start["ledge.x"] == pytest.approx(0.040, abs=0.002)
        # on the slot's centre line, within its clearance (the slot moved, the block followed)
        assert abs(truth["ledge.y"] - truth["scene.slot_y"]) <= 0.5 * 0.6e-3 + 1e-4
        # the draw moved the slot sideways by more than its clearance: no straight way in
        assert abs(truth["scene.slot_y"]) > 0.5e-3
        # no wall jammed against, from the first contact on (before it, until the tracking
        # offsets were in place at reset, their step squeezed the ledge to 2.8 N on seed 3;
        # since the bottom holds for two cycles the push starts from up to 2.62 N, seed 6)
        for phase in ("spiral_search", "approach_2", "approach_3", "move_2"):
            assert max(step.phases[phase].peaks().values()) < 3.0, phase
    # across the slot (sensor x) the controllers learned from zero vertices: in the push along
    # the slot, where they act, the main step's force error is well below that of the same step
    # with nothing learning (before it, the tracking offsets' squeeze along the ledge, which
    # is sensor x too, is left as it is)
    frozen = run_skill("slot", 1, learn=False, main_only=True, seed=seed).practice[0]
    rms = [step.phases["move_2"].rms()["x"] for step in result.practice]
    untaught = frozen.phases["move_2"].rms()["x"]
    print(f"slot seed {seed}, RMS force error across the slot in the push, per practice step "
          f"{[round(r, 3) for r in rms]}, nothing learning {untaught:.3f}")
    assert rms[-1] < 0.7 * untaught
    assert rms[-1] <= rms[0]


# Seeds 9 and 21 put the slot 2 mm off to one side: the block lands on that wall's top, and on
# the first practice step the spiral brings it to the very edge of the clearance (0.30-0.31 mm
# off the centre line, half the clearance is 0.30). On 21 it dropped in 1.5 mm against the
# wall's inner face, on 9 its edge snagged 0.02-0.2 mm down on the wall's top edge; either way
# the spiral, going on with its turn, drove it back into that face, the wall's friction kept
# the hands' z force on (so `in_slot` did not fire), and at 13.5 N across the slot the
# bolt-hand reached its 3 N*m torque limit. Now the push across ends the search (at_wall), the
# hands back off until the wall lets the block go, come down again and search from there.
# Since the tare averages the sensor noise (0.05 N here) seed 9's spiral misses that edge and
# drops the block straight in; seed 3's meets the wall in its place. Since the search also
# ends on the mean z force over 0.2 s, seed 21's drop against the face (the nut-hand read -0.1
# to -0.3 N for 0.08 s, short of five readings over -0.3 N) ends it before the push.
@pytest.mark.parametrize(("seed", "ends"), [(3, "at_wall"), (21, "in_slot")])
def test_slot_a_block_at_the_edge_of_the_clearance_is_not_driven_into_the_wall(
        seed: int, ends: str) -> None:
    result, truths = run_with_truth("slot", seed, practice=1)
    (step,) = result.practice
    assert step.success, step.cause
    labels = [e.label for e in step.events]
    assert labels[:3] == ["contact", ends, "free"], labels
    assert labels[-3:] == ["bottom", "wall", "wall"], labels
    # the search stops at the wall's push (the mean over 0.1 s past 3 N) or before it: before,
    # 13.5 N
    assert step.phases["spiral_search"].peaks()["x"] < 3.5
    if ends == "at_wall":  # a block free in the slot ends the second search at once
        assert step.phases["spiral_search_2"].peaks()["x"] < 3.0
    # cell ground truth: on the slot's floor, within its clearance, 40 mm along it (the search
    # moved it along the slot too, by up to 2 mm on 21)
    assert truths[0].done, truths[0].why


# Under 1 N of sensor noise (readings about 0.43 N std per cycle) a block that dropped into the
# gap clear of the walls did not end the search: the in-slot guard wanted five single readings
# over -0.3 N on both hands, and the noise kept one under. The spiral went on, drove the block
# (4 mm down by then) into a wall's face, the back-off's 3 mm did not free it and the check's
# descent took the face's friction for a wall's top: `not_in_slot` on every seed 0-7. Now the
# search reads the mean over 0.2 s (and the contacts, the bottom, the wall's push hold a cycle).
def test_slot_under_sensor_noise_of_1_n_ends_the_search_when_the_block_drops_in() -> None:
    start: dict[int, float] = {}
    depth: dict[str, float] = {}  # phase -> how far the block was in the slot at its end, mm

    def watch(cell, p) -> None:
        d = cell.diagnostics()
        start.setdefault(p.practice, d["ledge.z"])
        depth[p.phase] = 1e3 * (start[p.practice] - d["ledge.z"]) - 20.0  # walls' top: 20 mm

    result, truths = run_with_truth("slot", 0, {"sensor_noise_n": 1.0}, practice=1,
                                    watch=watch)
    (step,), (truth,) = result.practice, truths
    assert step.success, step.cause
    assert truth.done, truth.why
    labels = [e.label for e in step.events]
    assert labels[:3] == ["contact", "in_slot", "free"], labels
    assert "at_wall" not in labels
    # the search ended with the block less than 1.5 mm into the gap (before: 4 mm, at the face)
    assert 0.0 < depth["spiral_search"] < 1.5, depth
    peak = step.phases["spiral_search"].peaks()["x"]
    print(f"slot at 1 N of noise, seed 0: the search ended with the block "
          f"{depth['spiral_search']:.2f} mm into the gap, peak across {peak:.2f} N")
    assert peak < 3.0  # no wall met (before: 4.7 N, the face)


def test_screwing_with_both_hands_seats_the_bolt_with_both_wrists_turning(tmp_path) -> None:
    """Seed 001's screwing with both hands: bolt-hand and nut-hand face each other, both turn
    during the screw-in and take turns to re-grasp, and each learns its own cross-force
    controllers from zero vertices (bolt 2 mm off-centre, nut 1 mm off-centre in the jaws)."""
    rrd = tmp_path / "both.rrd"
    result = run_skill("screw_both", None, rrd=rrd)
    assert result.success, result.cause
    assert len(result.practice) == 2  # the curriculum's one screwing, then the main task
    rec = load_recording(rrd)
    for index, step in enumerate(result.practice):
        truth = step.diagnostics
        assert truth["thread_state"] == 4.0  # seated (cell ground truth)
        assert truth["thread.depth"] == pytest.approx(0.0185, abs=0.001)
        # the pair stays near the rendezvous (cell ground truth)
        drift = np.hypot(truth["hole.x"] - truth["scene.hole_x"],
                         truth["hole.z"] - truth["scene.hole_z"])
        assert drift < 0.010
        # both hands re-grasp, one at a time: the bolt and the nut are never both let go of
        open_hands: set[str] = set()
        opened = {"bolt_hand": 0, "nut_hand": 0}
        for e in step.events:
            if e.label == "regrasp" and "opens" in e.message:
                assert not open_hands, (e.time, open_hands)
                open_hands.add(str(e.arm))
                opened[str(e.arm)] += 1
            elif e.label == "regrasp":
                open_hands.discard(str(e.arm))
        assert opened["bolt_hand"] >= 2 and opened["nut_hand"] >= 1, opened
        # both wrists turn clockwise (each in its own frame) from the screw-in on, and the
        # bolt turns in the nut by the sum
        phases = [p for p in rec.phases() if p.practice == index]
        start = next(p.time for p in phases if p.phase == "screw_in")
        both = next(p.time for p in phases if p.phase == "screw_in_2")
        turned = {}
        for arm in ("bolt_hand", "nut_hand"):
            w = rec.scalars(f"arms/{arm}/wrist_angle").in_practice(index)
            dw = np.diff(w.values[w.sim_time >= start])
            turned[arm] = float(dw[dw > 0].sum()) / (2 * np.pi)
        print(f"screw_both step {index}: clockwise turns {turned}, bolt in the nut "
              f"{truth['thread.turns']:.2f}, pair drift {drift * 1e3:.1f} mm")
        assert turned["nut_hand"] > 1.5
        assert sum(turned.values()) == pytest.approx(truth["thread.turns"], abs=0.3)
        # while both turn the bolt-hand keeps its path across the axis and the nut-hand
        # follows: the common mode of the one internal force stays put (with both hands'
        # cross-force controllers on, the bolt-hand's tool went 7-9 mm across it). Counted
        # while it holds the bolt: a re-grasp takes the bolt where the nut-hand has put it.
        tool = rec.scalars("arms/bolt_hand/tool_position").in_practice(index)
        holds = [(e.time, "opens" not in e.message) for e in step.events
                 if e.label == "regrasp" and e.arm == "bolt_hand" and e.time >= both]
        edges = [both] + [t for t, _ in holds] + [np.inf]
        across = np.zeros(2)
        for k, (t0, t1) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            held = tool.values[(tool.sim_time >= t0) & (tool.sim_time < t1)]
            if (k == 0 or holds[k - 1][1]) and len(held) > 1:
                across += (held[-1] - held[0])[[0, 2]]  # the thread axis is world y
        assert np.hypot(*across) < 0.002, across
        # while both turn, each hand's cross force stays within a tolerance
        for arm in ("bolt_hand", "nut_hand"):
            for axis in "xy":
                f = rec.scalars(f"arms/{arm}/force/{axis}").in_practice(index)
                f = f.values[f.sim_time >= both]
                assert np.abs(f).max() < 2.5
                assert np.sqrt(np.mean(f**2)) < 0.4
        # the nut-hand's force error counts where a phase names it, in the turns of both: in
        # the bolt-hand's own phases it holds the nut against the bolt-hand's push with no
        # desired force of its own, and counting that read as 1.9 N RMS along z
        stats = step.to_dict()["per_arm"]
        assert stats["nut_hand"]["rms_force_error_n"]["z"] < 0.6, stats
        # ... so the bolt-hand has more counted cycles by exactly those of its own phases
        bolt_only = sum(s.n for name, s in step.phases.items()
                        if name in ("approach", "spiral_search", "notch_find", "screw_in"))
        assert step.force["bolt_hand"].n - step.force["nut_hand"].n == bolt_only > 0
    # the nut-hand's controllers started from zero vertices: what they put out, they learned
    for name in ("NutX", "NutY"):
        out = rec.scalars(f"controllers/{name}/output").in_practice(len(result.practice) - 1)
        assert np.abs(out.values).max() > 1e-6


def test_transport_internal_force_falls_over_practice_steps(tmp_path) -> None:
    # tracking errors of the arms make the internal force of the closed chain (seed 000 2.1)
    scenario = tmp_path / "transport_tracking.toml"
    scenario.write_text('name = "transport_tracking"\ntask = "transport"\n\n[params]\n'
                        "tracking_error_deg = 0.3\ncalibration_diff = 0.05\n")
    result = run_skill("transport", 5, scenario)
    assert result.success, result.cause
    # the skill's controllers act along tool x: the internal force along x is what they learn
    mse = [p.pooled().mse()["x"] for p in result.practice]
    print("transport: MSE of the internal force along x per practice step (N^2):",
          [round(m, 4) for m in mse])
    assert mse[-1] < 0.85 * mse[0]
    assert all(b <= a * 1.02 for a, b in zip(mse, mse[1:], strict=False))  # no relapse


def test_transport_practises_until_its_internal_force_stops_falling() -> None:
    """`repeat 8 until settled` (method.md section 4): the stage ends at the first step whose
    mean-squared internal force along x (what BoltX and NutX correct) fell by less than 5%,
    before its 8 steps, and the main task follows."""
    result = run_skill("transport", None)
    assert result.success, result.cause
    stages = [p.stage for p in result.practice]
    carry = stages.count("carry")
    assert 2 <= carry < 8 and stages == ["carry"] * carry + ["main"]
    errors = [p.force["bolt_hand"].mse()["x"] + p.force["nut_hand"].mse()["x"]
              for p in result.practice[:carry]]
    print("transport: MSE along x per carry step (N^2):", [round(e, 4) for e in errors])
    falls = [b / a for a, b in zip(errors, errors[1:], strict=False)]
    assert all(f <= 0.95 for f in falls[:-1]) and falls[-1] > 0.95
    assert any(f"stage carry settled after {carry} of 8 steps" in n for n in result.notes)


def grind_contact_force(rrd: Path, step: int) -> np.ndarray:
    """Both hands' z force over the contact phase of a practice step, after its first second
    (the contact transient)."""
    rec = load_recording(rrd)
    phases = [p for p in rec.phases() if p.practice == step]
    start = next(p.time for p in phases if p.phase == "move")  # the contact phase
    end = next(p.time for p in phases if p.phase == "move_2")
    fb = rec.scalars("arms/bolt_hand/force/z").in_practice(step)
    fn = rec.scalars("arms/nut_hand/force/z").in_practice(step)
    keep = (fb.sim_time >= start + 1.0) & (fb.sim_time < end)
    return fb.values[keep] + fn.values[keep]  # both hands press the ledge on the bar


def test_grind_holds_minus_5_newton_after_learning(tmp_path) -> None:
    """-5 N +- 1 N after the curriculum (seeds 0-7 of the shipped scenario all do). The skill's
    map starts close: the same main task run without learning holds -4.97 to -5.04 N (seeds
    0-7), and rule (c), which learns from the errors that persist rather than from each noisy
    cycle, keeps it there: after learning -4.97 to -5.01 N, the RMS deviation from -5 N 0.88 to
    1.20 times the written map's. Rule (a) took the mean's offset to 0.002 N but steepened
    the map near zero (seed 3: the deviation 1.29 times the written map's, 0.087 N), which under
    sensor noise went on until the ledge chattered (the next test)."""
    rrd = tmp_path / "grind.rrd"
    result = run_skill("grind", None, rrd=rrd, seed=3)
    assert result.success, result.cause
    total = grind_contact_force(rrd, len(result.practice) - 1)
    print(f"grind contact force after learning: mean {total.mean():.3f} N, "
          f"5-95% [{np.percentile(total, 5):.2f}, {np.percentile(total, 95):.2f}] N")
    assert total.mean() == pytest.approx(-5.0, abs=1.0)
    assert np.mean(np.abs(total + 5.0) <= 1.0) >= 0.95
    frozen_rrd = tmp_path / "grind_frozen.rrd"
    frozen = run_skill("grind", 1, rrd=frozen_rrd, learn=False, main_only=True, seed=3)
    assert frozen.success, frozen.cause
    untaught = grind_contact_force(frozen_rrd, 0)
    deviation = float(np.sqrt(np.mean((total + 5.0) ** 2)))
    untaught_deviation = float(np.sqrt(np.mean((untaught + 5.0) ** 2)))
    print(f"the same without learning: mean {untaught.mean():.3f} N; RMS deviation from -5 N "
          f"{deviation:.4f} learned, {untaught_deviation:.4f} without")
    assert abs(total.mean() + 5.0) < 0.05
    assert deviation < 1.25 * untaught_deviation


def test_grind_keeps_its_map_and_the_contact_under_sensor_noise() -> None:
    """At 0.5 N of sensor noise (the scenario has 0.05 N) every step grinds the whole 120 mm with
    the ledge on the bar (the cell's contact, every cycle). With rule (a) the noise's own
    correlation from cycle to cycle steepened the z maps near zero step after step (BoltZ's
    vertices at -0.5/+0.5 N: -0.02/+0.02 mm written, -0.21/+0.18 mm learned at 1 N) until the
    ledge chattered and a reading over 0 N ended the move as a lost contact: seeds 0-3 failed
    from 0.3 N on (this seed in step 1 at 0.5 N)."""
    result, truths = run_with_truth("grind", 0, {"sensor_noise_n": 0.5})
    assert result.success, result.cause
    assert len(result.practice) == 5
    assert all(t.done for t in truths), [t.why for t in truths]


def test_grind_under_vibration_takes_only_both_hands_loaded_for_the_bar() -> None:
    """At 0.025 deg of joint vibration the z maps learn unequal (seed 0 after three steps: NutZ's
    MedNeg/MedPos vertices +0.06/-0.07 mm, written -0.1/+0.1), and in free air the two hands
    squeeze the ledge between them, one reading -1.1 N on average and the other +1.1 N (peaks
    -/+2.7 N). With the bolt-hand's reading alone the approach of step 3 took that for the bar
    17 mm above it and the move ended 17 cycles in as a lost contact; the bar loads both hands."""
    result, truths = run_with_truth("grind", 0, {"vibration_deg": 0.025}, practice=4)
    assert result.success, result.cause
    assert len(result.practice) == 4
    assert all(t.done for t in truths), [t.why for t in truths]


def test_compare_against_a_pid_baseline_tuned_within_its_trial_budget(capsys) -> None:
    """`compare --baseline pid` on the real cell: the skill's run, then the main task with a
    PID loop per controller slot whose gains the coordinate search tuned in <= 3 trials."""
    import json

    from skilllang.cli import main

    skill = ROOT / "skills" / "hole_search.skill"
    code = main(["compare", str(skill), "--baseline", "pid", "--trials", "3", "--practice", "1",
                 "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    program = compile_file(skill)
    base = doc["baseline"]
    assert base["controller"] == "pid" and doc["skill"]["controller"] == "fuzzy"
    assert [p["task"] for p in base["practice"]] == [program.main_task]
    assert set(base["practice"][0]["rms_force_error_n"]) == {"x", "y", "z"}
    tuning = doc["pid_tuning"]
    assert 1 <= tuning["trials"] <= 3
    assert np.isfinite(tuning["cost"]) and tuning["cost"] > 0.0
    assert set(tuning["gains"]) == set(program.controllers)  # one PID per controller slot
    assert all(g["kp"] > 0.0 and g["ki"] >= 0.0 and g["kd"] >= 0.0
               for g in tuning["gains"].values())
