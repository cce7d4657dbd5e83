"""End-to-end: screw.skill's and screw_both.skill's guards against sensor noise and joint
vibration, on the real PyBullet cell, judged by the cell's ground truth (tests/ground_truth.py).

The first cases ran the first curriculum step (into_thread) to a failure before the
skill's contact, in_hole and notch guards were made to hold over time or over a mean: the notch
guard fired on a noisy reading or on the contact's swing with the tip still on the start
flank, so the screw-in turned a bolt that was not in its thread (docs/running.md, "Operating
envelope of screw.skill"). screw_both's first step (its one screwing) did the same before it
took these guards, its notch's impulse over 0.12 s (docs/running.md, "screw_both's guards"),
as screw.skill's since ("The notch's impulse over a period"); under vibration the spiral's
in_hole on the mean axial force stopped it on the block's face.
The last ones are small_turns' end check, the tip in the hole's mouth, and screw_both's
screw-in after a real notch under vibration (the tip had not followed the drop).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from ground_truth import run_with_truth

pytestmark = pytest.mark.slow  # end-to-end runs on the real cell: -m 'not slow' skips them


@dataclass
class DepthTrace:
    """In every cycle of notch_find: how deep the bolt's tip is (m, larger is deeper), as
    `depth_of(diagnostics)` reads it (in screw the tip's height over the hole's mouth, in
    screw_both, whose thread's axis is world y, the thread's own depth), and which turn of the
    start flank is under it (the ground truth's `thread.start_turn`)."""

    depth_of: Callable[[dict[str, float]], float]
    depths: list[float] = field(default_factory=list)
    start_turns: list[float] = field(default_factory=list)

    def __call__(self, cell, progress) -> None:
        if progress.phase == "notch_find":
            d = cell.diagnostics()
            self.depths.append(self.depth_of(d))
            self.start_turns.append(d["thread.start_turn"])


def below_mouth(d: dict[str, float]) -> float:
    return d["hole.z"] - d["bolt.tip_z"]


def thread_depth(d: dict[str, float]) -> float:
    return d["thread.depth"]


def assert_first_step_finds_the_real_notch(skill: str, seed: int, settings: dict[str, float],
                                           depth_of: Callable[[dict[str, float]], float]
                                           ) -> None:
    depth = DepthTrace(depth_of)
    result, truths = run_with_truth(skill, seed, settings, practice=1, watch=depth)
    (step,), (truth,) = result.practice, truths
    assert truth.done, truth.why
    assert step.success, step.cause
    labels = [e.label for e in step.events]
    assert labels[:3] == ["contact", "in_hole", "notch"], labels
    # the notch fired once the bolt had turned past the thread start: the start flank under the
    # tip dropped a pitch (a notch on noise or on the swing fired with the tip still on the
    # flank it began on); and the tip went down after it (a notch drops it about 2 mm; on the
    # flank it stays within 0.3 mm)
    assert depth.start_turns[-1] == depth.start_turns[0] - 1, depth.start_turns
    assert depth.depths[-1] - depth.depths[0] > 0.3e-3, (depth.depths[0], depth.depths[-1])


@pytest.mark.parametrize(("seed", "settings"), [
    # before: the notch 0.2 s into notch_find, on noise; the bolt dropped at the first re-grasp
    (2, {"sensor_noise_n": 1.5}),
    # before: the contact on noise at 0.62 s, 14 mm above the block; not advancing
    (5, {"sensor_noise_n": 1.5}),
    # before: in_hole 0.1 s after the contact and the notch 0.48 s later, on the contact's
    # swing, the tip on the block face (thread free); not advancing
    (7, {"vibration_deg": 0.075}),
    # a weak notch (the readings rise to -1 to -2 N only): passed before and must still pass;
    # with the impulse over 1.5 N instead of 1.4 N it was missed (the wrist limit)
    (4, {"sensor_noise_n": 1.0}),
    # before the notch's descent guard: the jump of two noisy readings with the mean over -2 N
    # fired 1.4 s into notch_find, the tip on the start flank; the bolt dropped at the first
    # re-grasp
    (5, {"sensor_noise_n": 2.0}),
])
def test_into_thread_under_noise_or_vibration_finds_the_real_notch(seed, settings) -> None:
    assert_first_step_finds_the_real_notch("screw", seed, settings, below_mouth)


def test_into_thread_under_vibration_waits_out_the_swing() -> None:
    """Vibration 0.1 deg, seed 5: with the notch's impulse within 0.1 s the guard fired 2.1 s
    into notch_find on the contact's swing, the tip on the start flank; the screw-in turned a
    bolt not in its thread and dropped it at the first re-grasp (truth: free). Within 0.12 s,
    a period, the swing cancels and the real notch fires 0.4 s later. (The tip's drop is no
    test here: it was 3.2 mm below the mouth as notch_find began, 2.7 mm at the notch.)"""
    result, (truth,) = run_with_truth("screw", 5, {"vibration_deg": 0.1}, practice=1)
    (step,) = result.practice
    assert truth.done, truth.why
    assert step.success, step.cause
    assert [e.label for e in step.events][:3] == ["contact", "in_hole", "notch"]


@pytest.mark.parametrize(("seed", "settings"), [
    # before (single readings): in_hole on z 0.16 s after the contact and the notch 0.12 s
    # later, both on noise; the bolt dropped at the first re-grasp
    (0, {"sensor_noise_n": 1.5}),
    # before: in_hole on z 0.1 s after the contact, the notch 0.34 s later on the swing; the
    # bolt dropped
    (1, {"vibration_deg": 0.075}),
    # a weak notch: passed before; with screw.skill's impulse within 0.1 s it was missed (the
    # jump had fallen under 1.4 N when the mean passed -2 N: the wrist limit)
    (4, {"sensor_noise_n": 1.0}),
])
def test_screw_both_under_noise_or_vibration_finds_the_real_notch(seed, settings) -> None:
    assert_first_step_finds_the_real_notch("screw_both", seed, settings, thread_depth)


SCREW = Path(__file__).resolve().parent.parent / "skills" / "screw.skill"


@dataclass
class StateAtNotchStart:
    """The thread state in the first cycle of notch_find: where the spiral left the tip."""

    state: float | None = None

    def __call__(self, cell, progress) -> None:
        if progress.phase == "notch_find" and self.state is None:
            self.state = cell.diagnostics()["thread_state"]


@pytest.mark.parametrize("seed", [1, 7])
def test_the_spiral_stops_only_with_the_tip_in_the_mouth_under_vibration(seed) -> None:
    """Vibration 0.1 deg, stage 1: the spiral's in_hole fired on the mean axial force with the
    tip on the block's face, 4.2-4.7 mm off the hole (thread free), the notch on the face
    after it, and the screw-in dropped the bolt at the first re-grasp."""
    at_notch = StateAtNotchStart()
    result, (truth,) = run_with_truth("screw", seed, {"vibration_deg": 0.1}, practice=1,
                                      watch=at_notch)
    (step,) = result.practice
    assert "in_hole" in [e.label for e in step.events]
    assert at_notch.state in (1.0, 2.0), at_notch.state  # on_start or engaged, not free
    assert step.success == truth.done, (step.cause, truth.why)


def test_screw_both_spiral_stops_only_with_the_tip_in_the_mouth_under_vibration() -> None:
    """Vibration 0.1 deg, seed 3: the spiral's in_hole on the mean axial force fired 4.1 s into
    the spiral with the tip on the block's face, 3.9 mm off the hole (thread free), and the
    notch search ran to the wrist limit. On the cross force only, the spiral goes on to the
    mouth and the screwing seats."""
    at_notch = StateAtNotchStart()
    result, (truth,) = run_with_truth("screw_both", 3, {"vibration_deg": 0.1}, practice=1,
                                      watch=at_notch)
    (step,) = result.practice
    assert at_notch.state in (1.0, 2.0), at_notch.state  # on_start or engaged, not free
    assert truth.done, truth.why
    assert step.success, step.cause


@dataclass
class SpiralContact:
    """The bolt-hand's axial force (N) and tool height (m, base frame) in every cycle of one
    practice step's spiral_search."""

    practice: int
    forces: list[float] = field(default_factory=list)
    heights: list[float] = field(default_factory=list)

    def __call__(self, cell, progress) -> None:
        if progress.practice == self.practice and progress.phase == "spiral_search":
            state = cell.state("bolt_hand")
            self.forces.append(float(state.wrench[2]))
            self.heights.append(float(state.tool_position[2]))


@pytest.mark.parametrize("seed", [1, 4])
def test_small_turns_spiral_follows_the_tip_into_the_mouth_under_vibration(seed) -> None:
    """Vibration 0.1 deg: small_turns' spiral held its contact with the ZCtl learned in stages 1
    and 2 under the vibration, whose map has the wrong sign between about +0.5 and +2 N of
    error (seed 1 also at +3 N, an unloaded tip). The hand drew back from the underloaded
    contact (seed 4: -0.8 N on average over the spiral, the tip only 1 mm into the chamfer on
    its passes over the mouth, the cross force under in_hole's 2 N) or ran off upward in free
    air (seed 1: 180 mm), and the spiral reached its radius (truth: free). small_turns holds
    its contacts with ZSeek, the written map that is never learned: the contact stays loaded,
    the hand follows the tip down into the mouth and the stage passes with the tip there."""
    contact = SpiralContact(practice=2)
    result, truths = run_with_truth("screw", seed, {"vibration_deg": 0.1}, practice=3,
                                    watch=contact)
    assert [p.task for p in result.practice] == ["into_thread", "thread_hold", "small_turns"]
    for step, truth in zip(result.practice, truths, strict=True):
        assert step.success == truth.done, (step.task, step.cause, truth.why)
    assert result.practice[-1].success, result.practice[-1].cause
    forces = np.array(contact.forces)
    assert forces.mean() < -2.0, forces.mean()  # loaded (before: -0.8 and -0.2 N)
    # the hand went down after the tip (before: 0.7 mm and 180 mm up)
    assert contact.heights[-1] - contact.heights[0] < -1.5e-3, (contact.heights[0],
                                                                contact.heights[-1])


def test_small_turns_end_check_fails_a_tip_left_on_the_face(tmp_path) -> None:
    """The check itself: a small_turns whose spiral is cut short after 1 s leaves the tip on
    the face, 2-3 mm off the hole; the check moves it across, nothing stops it, it fails as
    out_of_mouth. The stages before it, unchanged, pass it as before."""
    text = SCREW.read_text(encoding="utf-8")
    # small_turns' own spiral (find_hole's holds its contact with ZCtl)
    spiral = ("    spiral_search bolt_hand radius 12 mm pitch 1 mm speed 3 mm/s force z = -3 N"
              " using ZSeek\n")
    old = (spiral + "        until |force(bolt_hand, x)| > 2 N for 0.06 s as in_hole\n"
           "        until |force(bolt_hand, y)| > 2 N for 0.06 s as in_hole\n"
           "        fail after 155 s as hole_not_found\n    do turn_and_back\n")
    assert text.count(old) == 1
    short = spiral + "        until after 1 s as cut_short\n    do turn_and_back\n"
    path = tmp_path / "screw_short.skill"
    path.write_text(text.replace(old, short), encoding="utf-8")
    result, truths = run_with_truth(path, 0, practice=3)
    steps = result.practice
    assert [s.success for s in steps] == [True, True, False], [s.cause for s in steps]
    assert [t.done for t in truths] == [True, True, False], [t.why for t in truths]
    assert "out_of_mouth" in (steps[-1].cause or ""), steps[-1].cause
    assert steps[-1].phase == "move_2"


@dataclass
class EngageTrace:
    """The thread state in every cycle of the first screw_in, and the tip's depth there."""

    states: list[float] = field(default_factory=list)
    depths: list[float] = field(default_factory=list)

    def __call__(self, cell, progress) -> None:
        if progress.phase == "screw_in":
            d = cell.diagnostics()
            self.states.append(d["thread_state"])
            self.depths.append(d["thread.depth"])


def test_screw_both_follows_the_notchs_drop_under_vibration() -> None:
    """Vibration 0.1 deg, seed 1, the first step: the notch is real (the start flank drops a
    pitch 2.3 s into notch_find). With the search on BoltZ, learned through the spiral and the
    search under the vibration, the map had turned the wrong sign and drew the hand back from
    the unloaded contact: the screw-in turned back across the thread start with the tip 2.78 mm
    deep where 2.99 engages, the thread never engaged and the first re-grasp dropped the bolt
    (truth: free). On BoltZFind, the written map, the tip follows the drop and the thread
    engages as the screw-in crosses the start, within its first 0.2 s."""
    engage = EngageTrace()
    result, (truth,) = run_with_truth("screw_both", 1, {"vibration_deg": 0.1}, practice=1,
                                      watch=engage)
    (step,) = result.practice
    assert [e.label for e in step.events][:3] == ["contact", "in_hole", "notch"]
    assert 2.0 in engage.states[:10], (engage.states[:10], engage.depths[:10])  # engaged
    assert truth.done, truth.why
    assert step.success, step.cause


@dataclass
class CheckTrace:
    """At the first cycle of each screw_in after the first: the phase, the practice step and
    the cell's `thread_state` (2: engaged)."""

    carried: list[tuple[str, int, float]] = field(default_factory=list)
    _last: str = ""

    def __call__(self, cell, progress) -> None:
        if progress.phase != self._last and progress.phase.startswith("screw_in_"):
            self.carried.append((progress.phase, progress.practice,
                                 cell.diagnostics()["thread_state"]))
        self._last = progress.phase


def test_screw_both_checks_the_thread_across_its_screw_ins_under_vibration() -> None:
    """Vibration 0.1 deg, seed 21: BoltZ's map, learned in the first step under the vibration,
    swings the axial contact (-10 to +4 N) and the hands 1 mm about their mean in the main
    step. Its second screw-in, the bolt engaged and advancing, began a new thread check from a
    single reading on a crest of that swing and stopped as not advancing (107 deg turned,
    0.43 mm of 0.44 advanced; truth: engaged 1.6 turns in, held). The bolt-hand turns on from
    the first screw-in without letting go, so its check goes on with that one's means: both
    steps seat."""
    trace = CheckTrace()
    result, truths = run_with_truth("screw_both", 21, {"vibration_deg": 0.1}, watch=trace)
    assert [s.cause for s in result.practice] == [None, None]
    assert all(t.done for t in truths), [t.why for t in truths]
    # the bolt was in its thread when the both-hands screw-in began, in both steps
    assert [(phase, state) for phase, _, state in trace.carried
            if phase == "screw_in_2"] == [("screw_in_2", 2.0)] * 2


def test_screw_both_keeps_boltz_within_its_learning_bound_under_vibration() -> None:
    """Vibration 0.1 deg, seed 23: unbounded, rule (c) credited the vibration to BoltZ's
    corrections and steepened its map to -1.69/-0.32/+1.46 mm near zero after the first step
    (written -0.02/0/+0.02), with its +4 N vertex at -0.53 mm, and the main step's z RMS was
    2.99 N. With `bound 0.5 mm` every vertex stays within 0.5 mm and on its written side of
    zero (docs/fuzzy.md, "Bounded learning"), both steps seat, and the z RMS is 2.51 N."""
    result, truths = run_with_truth("screw_both", 23, {"vibration_deg": 0.1})
    assert [s.cause for s in result.practice] == [None, None]
    assert all(t.done for t in truths), [t.why for t in truths]
    v = result.completed_vertices["BoltZ"]
    assert np.abs(v).max() <= 0.5e-3 + 1e-12
    assert np.all(v[:4] <= 0.0) and np.all(v[5:] >= 0.0)
    assert v[5] - v[3] > 0.0  # rising through zero
    assert result.practice[-1].pooled().rms()["z"] < 2.75  # the main step, as `sweep` gives it


def first_step_found_the_hole_beyond(seed: int, setting: dict[str, float], radius: float,
                                     skill: str = "screw") -> None:
    """The first practice step on `setting` succeeds, the cell agreeing, its spiral having found
    the hole past `radius`."""
    from skilllang.runtime.motion import spiral_radius

    result, (truth,) = run_with_truth(skill, seed, setting, practice=1)
    (step,) = result.practice
    assert step.success, step.cause
    assert truth.done, truth.why
    times = {e.label: e.time for e in step.events if e.label in ("contact", "in_hole")}
    # the spiral starts at the contact: 3 mm/s along a 1 mm pitch
    assert spiral_radius(times["in_hole"] - times["contact"], 3e-3, 1e-3) > radius


def test_the_spiral_reaches_a_hole_beyond_7_mm() -> None:
    """A 4.5 mm grasp offset, seed 4: the tip lands more than 7 mm from the hole (with the 7 mm
    spiral of before, seeds 3 and 4 stopped `spiral_search` at its radius, truth: free). The
    longer spiral (10 mm, 12 mm since) goes on along the same path and finds it: stage 1 goes
    into the thread."""
    first_step_found_the_hole_beyond(4, {"grasp_offset_mm": 4.5}, 7e-3)


def test_the_spiral_reaches_a_hole_beyond_10_mm() -> None:
    """A 0.3 deg tracking error, seed 8: the spiral is centred about 12 mm from the hole (with
    the 10 mm spiral of before, stage 1 stopped `spiral_search` at its radius, truth: free; seed
    3 so in small_turns). The 12 mm spiral goes on along the same path and finds it: stage 1
    goes into the thread."""
    first_step_found_the_hole_beyond(8, {"tracking_error_deg": 0.3}, 10e-3)


def test_screw_boths_spiral_reaches_a_hole_beyond_5_mm() -> None:
    """A 5 mm block error, seed 3: the tip's hole lies beyond 5 mm along the spiral (with the
    5 mm spiral of before, seeds 1, 3 and 4 stopped `spiral_search` at its radius, truth: free
    or on the thread start). The 10 mm spiral goes on along the same path and finds it: the one
    screwing seats."""
    first_step_found_the_hole_beyond(3, {"block_position_error_mm": 5.0}, 5e-3, "screw_both")
