"""Scenario parameters at the ends of their ranges on the real cell: a run fails for the right
reason (a grip too weak to hold the part is a lost part, not a search that found nothing) and
a parameter does what its row in docs/cell.md says at its extremes (a vibration at 50 or 100 Hz
vibrates)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from test_sequences import line_of

from skilllang.cell import PyBulletCell
from skilllang.cell.api import Scenario
from skilllang.cli import main
from skilllang.record import load_recording

# The bolt-hand approaches the block face; nothing else.
APPROACH = """skill reach
task t
    approach bolt_hand speed 5 mm/s
        until force(bolt_hand, z) < -2 N as contact
        fail after 10 s as no_contact
main t
"""

DROPPED = ("lost part: bolt_hand dropped its part before the first cycle, while the cell "
           "settled after reset (its grip cannot hold the part)")


@pytest.mark.parametrize("setting", ["grip_force_n=0", "grip_friction=0"])
def test_a_grip_that_cannot_hold_the_part_at_reset_stops_as_a_lost_part(
        setting: str, tmp_path: Path, capsys) -> None:
    """With no grip the bolt falls while the cell settles: before, the run went on without it
    (the approach met the block with the empty hand) and failed as a spiral that found no
    hole; now the first cycle stops it, naming the phase and the lost part."""
    skill, rrd = tmp_path / "reach.skill", tmp_path / "reach.rrd"
    skill.write_text(APPROACH)
    code = main(["run", str(skill), "--set", setting, "--record", str(rrd), "--json"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "Traceback" not in err
    doc = json.loads(out)
    step = doc["practice"][0]
    where = f"phase 'approach' (approach at {skill}:{line_of(APPROACH, '    approach ')}:5)"
    assert step["cause"] == f"{where}: {DROPPED}"
    assert doc["cause"] == step["cause"] and step["cause"] in err
    assert step["phase"] == "approach" and step["sim_time_s"] == 0.0
    assert step["diagnostics"]["bolt_hand.holding"] == 0.0
    rec = load_recording(rrd)  # complete: the abort event and both summaries
    assert [e.label for e in rec.events() if e.label == "abort"] == ["abort"]
    assert rec.practice_summaries()[0]["cause"] == step["cause"]
    assert rec.summary is not None and rec.summary["success"] is False


def test_the_two_arm_ledge_dropped_at_reset_is_a_lost_part_not_a_failed_close(
        tmp_path: Path, capsys) -> None:
    """transport.skill starts by closing both hands on the ledge: with no grip the ledge has
    fallen by then, which said `bolt_hand did not grasp its part`."""
    rrd = tmp_path / "t.rrd"
    code = main(["run", "skills/transport.skill", "--set", "grip_force_n=0", "--practice", "1",
                 "--record", str(rrd), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["practice"][0]["cause"].endswith(DROPPED)


def wrist_per_physics_step(cell: PyBulletCell, cycles: int) -> np.ndarray:
    """The bolt-hand's wrist joint after every physics step of `cycles` control cycles."""
    arm = cell._arms["bolt_hand"]
    out: list[float] = []
    sample = arm.sample

    def spy() -> None:
        sample()
        out.append(pb.getJointState(arm.body, arm.joints[5], physicsClientId=cell.client)[0])

    arm.sample = spy  # type: ignore[method-assign]
    try:
        for _ in range(cycles):
            cell.step()
    finally:
        del arm.sample
    return np.array(out)


@pytest.mark.parametrize("hz", [50.0, 100.0])
def test_a_vibration_at_a_multiple_of_the_control_rate_vibrates(hz: float) -> None:
    """The joint-target vibration was evaluated once per 20 ms control cycle: at 50 or 100 Hz
    every cycle saw the same phase, a constant offset (runs at 100 Hz were bit for bit those at
    0 Hz). Sampled at the physics rate the wrist swings within every cycle."""
    cell = PyBulletCell()
    try:
        swing = {}
        for f in (0.0, hz):
            cell.reset(Scenario("v", "screw", {"vibration_deg": 1.0, "vibration_hz": f}), 3)
            q = wrist_per_physics_step(cell, 30)[50:]  # past the switch-on
            swing[f] = float(np.ptp(q))
        assert swing[0.0] < np.radians(0.05)  # a constant offset: the wrist settles
        assert swing[hz] > np.radians(0.1), np.degrees(swing[hz])
    finally:
        cell.close()


@pytest.mark.parametrize("diff", [-0.5, 0.5])
def test_a_sensor_with_a_calibration_gain_reads_zero_after_the_tare(diff: float) -> None:
    """The sensors' filters settled after the reset on the reading with the gain applied a
    second time: at calibration_diff -0.5 the still bolt-hand read -1.3 N along z under the
    ledge, and hole_search.skill's approach took that for its contact (and "succeeded" 20 mm
    above the peg)."""
    cell = PyBulletCell()
    try:
        cell.reset(Scenario("c", "hole_search", {"calibration_diff": diff}), 0)
        worst = 0.0
        for _ in range(40):
            cell.step()
            for arm in cell.arms:
                worst = max(worst, float(np.abs(cell.state(arm).wrench[:3]).max()))
        assert worst < 0.1, worst
    finally:
        cell.close()
