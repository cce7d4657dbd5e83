"""Runs on the real cell whose reported outcome disagreed with the cell's ground truth (the
task reported done with the part somewhere else): each now fails, naming why, and the cell
confirms that the task was not done (tests/ground_truth.py judges it from the part poses)."""

from __future__ import annotations

from pathlib import Path

import pytest
from ground_truth import run_with_truth

ROOT = Path(__file__).resolve().parents[1]


def only_step(skill: str, seed: int, **settings: float):
    result, truths = run_with_truth(skill, seed, settings, practice=1)
    (step,) = result.practice
    (truth,) = truths
    return step, truth


def test_a_slot_far_off_fails_the_check_across_it_instead_of_reading_as_inserted() -> None:
    """The slot 41 mm off (block_position_error_mm 50, seed 1): the block went 26 mm down beside
    the wall without contact ("in the slot"), landed on the floor's edge ("bottom") and was
    pushed along beside the wall, a success. In the slot a wall stops the block within the
    clearance on either side; here nothing does on one side."""
    step, truth = only_step("slot", 1, block_position_error_mm=50.0)
    assert abs(step.diagnostics["ledge.y"] - step.diagnostics["scene.slot_y"]) > 0.03
    assert not truth.done, truth.why
    assert not step.success
    # the first check goes towards the wall the block hangs beside; the second finds none
    assert step.phase == "move_4"  # move is the back-off, move_2 the push
    assert "fail guard 'not_in_slot' fired (travel(bolt_hand) > 1.5 mm)" in str(step.cause)


def test_a_slot_far_off_under_sensor_noise_does_not_read_a_wall_in_the_floors_friction() -> None:
    """The slot 41 mm off under 1 N of sensor noise (seed 7): the block went down beside the
    wall and the first check met that wall's outer face; the second, moving away from it over
    the floor, ended on single readings over 1 N on both hands (the floor's friction, up to
    0.9 N on one hand, and the noise) before the tool had travelled 1.5 mm: a success beside
    the slot. The check now ends on the mean over 0.1 s passing 1.2 N."""
    step, truth = only_step("slot", 7, block_position_error_mm=50.0, sensor_noise_n=1.0)
    assert abs(step.diagnostics["ledge.y"] - step.diagnostics["scene.slot_y"]) > 0.03
    assert not truth.done, truth.why
    assert not step.success
    assert step.phase in ("move_3", "move_4")  # a check across, not an earlier guard
    assert "fail guard 'not_in_slot' fired (travel(bolt_hand) > 1.5 mm)" in str(step.cause)


def test_a_block_started_above_the_walls_top_is_not_taken_for_inserted() -> None:
    """Started 30 mm above the walls (ledge_start_height_mm 30; the skill's free descent of
    26 mm reads as "in the slot"), the block came down on a wall's top 4 mm further and was
    pushed along it, 30 mm above the slot's floor, a success. A bottom less than 20 mm down is
    a wall's top: the slot is 30 mm deep. Since the skill comes down a second time (after
    backing off a wall, up to 5 mm without contact), a block 30 mm up meets the wall's top in
    that descent and the second search puts it in; 35 mm up it goes down both free descents
    (26 + 5 mm) and still lands on the wall's top in the check."""
    step, truth = only_step("slot", 0, ledge_start_height_mm=35.0)
    assert not truth.done, truth.why
    assert not step.success
    assert step.phase == "approach_3" and "'not_in_slot'" in str(step.cause)
    step, truth = only_step("slot", 0, ledge_start_height_mm=30.0)
    assert truth.done, truth.why
    assert step.success, step.cause
    assert [e.label for e in step.events][:4] == ["in_slot", "in_slot", "free", "contact"]


def test_a_block_straight_over_the_slot_is_not_taken_for_one_on_a_wall() -> None:
    """The slot right under the block (block_position_error_mm 0): the block goes 6 mm into it
    on the first descent and 5 mm more on the second (the one after backing off a wall), so the
    check's descent meets the floor 19 mm down. With the check's bound at 20 mm, the one it
    had when there was a single descent, that read as a wall's top: a false failure with the
    block on the slot's floor."""
    step, truth = only_step("slot", 0, block_position_error_mm=0.0)
    assert truth.done, truth.why
    assert step.success, step.cause
    labels = [e.label for e in step.events]
    assert labels[:5] == ["in_slot", "in_slot", "free", "in_slot", "in_slot"], labels


def test_hole_search_does_not_find_the_hole_in_free_air() -> None:
    """hole_search took the bolt-hand's reading under -1 N for the contact: while the cell
    switched the arms' tracking offsets on after the tare, their jolt squeezing the ledge (0.3
    deg) gave it in free air, 20 mm above the bolt; both hands then read unloaded, "hole
    found", and the ledge went 5 mm down through the air, a success with the ledge 15 mm over
    the bolt's top. The contact now needs both hands: a squeeze loads one and unloads the
    other."""
    step, truth = only_step("hole_search", 0, tracking_error_deg=0.3)
    assert step.success == truth.done, (step.cause, truth.why)
    labels = [e.label for e in step.events]
    assert "contact" in labels
    contact = step.events[labels.index("contact")].time
    assert contact > 4.0  # the move across (1.1 s), then 20 mm down at 5 mm/s


CONFIRM = (
    "    approach both speed 1 mm/s force z = -1.75 N using BoltZ, NutZ, BoltX, BoltY, NutX, NutY\n"
    "        until mean force(bolt_hand, z) < -1 N within 0.1 s\n"
    "            and mean force(nut_hand, z) < -1 N within 0.1 s as on_bolt\n"
    "        fail after 10 s as no_contact\n")


def without_confirmed_contact(tmp_path: Path) -> Path:
    """hole_search.skill without the approach that confirms the first contact."""
    text = (ROOT / "skills" / "hole_search.skill").read_text()
    assert text.count(CONFIRM) == 1
    path = tmp_path / "hole_search.skill"
    path.write_text(text.replace(CONFIRM, ""))
    return path


@pytest.mark.parametrize("seed", [0, 3])
def test_hole_search_takes_a_contact_in_free_air_on_down_to_the_bolt(seed: int) -> None:
    """Sensor noise 2 N: the first approach's contact fires in free air (seeds 0 and 3, before
    4 s, the ledge 10-20 mm over the bolt's top). The z loops holding the search's -1.75 N then
    take the ledge on down, and the contact is confirmed at the bolt, about 5 s in: the step
    seats, and the cell agrees."""
    step, truth = only_step("hole_search", seed, sensor_noise_n=2.0)
    labels = [e.label for e in step.events]
    assert labels[:2] == ["contact", "on_bolt"], labels
    assert step.events[0].time < 4.0  # in free air
    assert step.events[1].time > 4.5  # at the bolt
    assert truth.done, truth.why
    assert step.success, step.cause


@pytest.mark.parametrize("seed", [0, 3])
def test_hole_search_in_free_air_fails_the_check_across_instead_of_meeting_walls(
        seed: int, tmp_path: Path) -> None:
    """Sensor noise 2 N: both hands read under -1 N in the same cycle about once in a hundred,
    and the contact fires in free air (seed 0 1.6 s in, seed 3 2.1 s, 20 mm over the bolt;
    since it asks the last 3 cycles' mean under -0.6 N as well, about once in 450: 2.7 s and
    2.2 s).
    Both hands read unloaded ("hole found") and the ledge goes 5 mm down through the air.
    The check across then met "walls": guards on either hand's force across fired on the
    closed chain's squeeze (1-2 N in free air, the same force with opposite signs in the two
    hands) or on the noise, and both seeds reported success once the tare averaged the noise.
    A wall pushes the ledge back, both hands reading it with the same sign for 0.1 s; in free
    air the first move goes its 3.5 mm and fails. (The skill now confirms the contact on the z
    loops' force and takes such a ledge on down: the check is tested without that phase.)"""
    step, truth = only_step(str(without_confirmed_contact(tmp_path)), seed, sensor_noise_n=2.0)
    assert not truth.done, truth.why
    assert not step.success
    labels = [e.label for e in step.events]
    assert labels[:2] == ["contact", "hole_found"], labels
    assert step.events[0].time < 4.0  # in free air: the ledge is 20 mm over the bolt then
    assert step.phase == "move_4"  # the first move across
    assert "fail guard 'not_round_bolt' fired (travel(bolt_hand) > 3.5 mm)" in str(step.cause)


def test_a_ledge_dragged_off_the_bolt_fails_the_check_across_it_instead_of_reading_as_on_it(
        ) -> None:
    """The bolt 8 mm off its place (seed 4): the spiral dragged the ledge off the bolt's top
    along world x, the ledge (30 mm wide there) fell beside the bolt, both hands unloaded
    ("hole found") and it went 5 mm down freely, a success with the hole 22 mm off the bolt.
    Round the bolt the hole's walls stop the ledge within the clearance on either side; here
    nothing does on one side."""
    step, truth = only_step("hole_search", 4, block_position_error_mm=8.0)
    assert not truth.done, truth.why
    assert not step.success
    # the check going down (move_3) passed it, and so did the first wall (move_4): the bolt
    # touches the ledge's side
    assert step.phase == "move_5"
    assert "fail guard 'not_round_bolt' fired (travel(bolt_hand) > 3.5 mm)" in str(step.cause)


@pytest.mark.slow
def test_a_bolt_hand_closes_on_the_same_place_of_the_bolt_at_every_regrasp() -> None:
    """`screw` with tracking error 0.3 deg, seed 0, reported seated with the head 0.33 mm off
    the face: the re-grasping hand went back to where it let go in the base frame, but the
    block had sprung up 3 mm with the unloaded nut-hand, so the jaws closed 0.5-1.6 mm lower on
    the bolt each time. After six re-grasps the fingertips reached the block, and their
    friction on it, turning, gave the torque impulse taken for the seating. Now the hand
    returns to that place in the nut-hand's frame: the grasp point along the bolt stays put."""
    import numpy as np
    import pybullet as pb

    grasp: dict[int, list[float]] = {}  # practice step -> grasp point along the bolt, m

    def watch(cell, p) -> None:
        st = cell.state("bolt_hand")
        if not st.gripper_closed:
            return
        pos, q = pb.getBasePositionAndOrientation(cell._scene.parts["bolt"],
                                                  physicsClientId=cell.client)
        axis = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)[:, 2]
        grasp.setdefault(p.practice, []).append(float(axis @ (st.tool_position - pos)))

    result, truths = run_with_truth("screw", 0, {"tracking_error_deg": 0.3}, watch=watch)
    main = result.practice[-1]
    assert main.task == "screw" and main.regrasps >= 6
    assert main.success and truths[-1].done, truths[-1].why
    along = np.array(grasp[main.index]) * 1e3
    assert along.max() - along.min() < 0.6, (along.min(), along.max())  # mm (was 3.5)
