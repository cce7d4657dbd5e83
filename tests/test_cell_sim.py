"""The simulated cell: kinematics, sensors, grasps, closed chains, seeds, uncertainties."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import numpy as np
import pybullet as pb
import pytest

from skilllang.cell import PyBulletCell, load_scenario
from skilllang.cell.api import Scenario
from skilllang.cell.kinematics import forward
from skilllang.cell.parts import BlockGeometry
from skilllang.cell.scenario import PARAMS
from skilllang.cell.scenes import FIXTURE_MASS

B, N = "bolt_hand", "nut_hand"
G = 9.81


@pytest.fixture(scope="module")
def cell() -> Iterator[PyBulletCell]:
    c = PyBulletCell()
    yield c
    c.close()


def run(cell: PyBulletCell, cycles: int, move: Callable[[int], None] | None = None) -> None:
    for k in range(cycles):
        if move is not None:
            move(k)
        cell.step()


def gripper_mass(cell: PyBulletCell, arm: str) -> float:
    """Mass hanging below the F/T sensor joint: palm, fingers and the tool marker."""
    a = cell._arms[arm]
    links = range(a.sensor_joint, pb.getNumJoints(a.body, physicsClientId=cell.client))
    return sum(pb.getDynamicsInfo(a.body, j, physicsClientId=cell.client)[0] for j in links)


def test_kinematics_agree_with_pybullet(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 0)
    a = cell._arms[B]
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(a.lower, a.upper)
        a.set_configuration(q)
        p, r, _, _ = forward(a.chain, q)
        p_pb, r_pb = a.tool_pose()
        assert np.allclose(p, p_pb, atol=1e-6) and np.allclose(r, r_pb, atol=1e-6)


def test_a_still_grasped_bolt_reads_its_weight_before_tare_and_zero_after(
        cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 1)
    run(cell, 10)
    d = cell.diagnostics()
    bolt = pb.getDynamicsInfo(cell._scene.parts["bolt"], -1, physicsClientId=cell.client)[0]
    weight = (gripper_mass(cell, B) + bolt) * G
    # Tool Z points down: gravity pulls the tool along +Z, the load on it is +weight.
    assert d[f"{B}.raw_fz"] == pytest.approx(weight, rel=0.05)
    assert abs(d[f"{B}.raw_fx"]) < 0.05 * weight and abs(d[f"{B}.raw_fy"]) < 0.05 * weight
    assert np.abs(cell.state(B).wrench[:3]).max() < 0.05  # tared at reset
    assert np.abs(cell.state(B).wrench[3:]).max() < 0.005
    assert cell.state(B).holding and cell.state(N).holding


def test_the_tare_leaves_no_bias_of_one_noisy_reading(cell: PyBulletCell) -> None:
    """At 1.5 N of sensor noise, seed 15: tared on one reading, the still bolt-hand read
    +1.96/-0.95/-1.46 N on average in free air, enough to fire screw.skill's contact and
    in_hole guards 10-12 mm above the block (docs/running.md, "The drops at noise 1.5 N,
    traced"). The tare averages the noise of its last still cycles."""
    noisy = load_scenario("default")
    cell.reset(Scenario("noisy", noisy.task, {**noisy.params, "sensor_noise_n": 1.5}), 15)
    readings = []
    for _ in range(100):
        cell.step()
        readings.append(cell.state(B).wrench[:3])
    bias = np.mean(readings, axis=0)
    assert np.abs(bias).max() < 0.5, bias  # the readings' own scatter is about 0.6 N


def test_safety_limits_and_arm_state(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 1)
    assert cell.safety.max_force > 10.0 and cell.safety.max_torque > 0.5
    assert cell.control_period == pytest.approx(0.02)
    s = cell.state(B)
    lo, hi = s.wrist_limits
    assert lo < s.wrist_angle < hi and hi - lo < np.radians(360.0)  # a thread needs regrasps
    assert np.allclose(s.tool_rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-3)  # facing down
    assert 0.1 < s.shoulder_wrist_distance < 0.45
    d0 = s.shoulder_wrist_distance
    run(cell, 20, lambda k: cell.command(B, np.array([0.0, 0.0, -1e-3]), np.zeros(3)))
    assert cell.state(B).shoulder_wrist_distance != pytest.approx(d0, abs=1e-3)
    assert cell.physics_steps() == 20 * 5 and cell.time() == pytest.approx(0.4)


def test_commands_move_the_tool_in_its_frame_and_stop_freezes(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 1)
    p0 = cell.state(B).tool_position
    run(cell, 25, lambda k: cell.command(B, np.array([0.0, 0.0, -4e-4]), np.zeros(3)))
    run(cell, 15)
    s = cell.state(B)
    assert s.tool_position[2] - p0[2] == pytest.approx(0.01, abs=1e-3)  # -Z tool = up
    cell.stop()
    held = cell.state(B).tool_position
    run(cell, 10)
    assert np.linalg.norm(cell.state(B).tool_position - held) < 5e-4


def transport(cell: PyBulletCell, params: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Carry the ledge 10 cm along x with both hands, then hold it for 0.5 s; per cycle the
    internal force (ground truth) and the norm of the force the bolt-hand's sensor reads."""
    cell.reset(Scenario("t", "transport", params), 4)
    internal, sensed = [], []
    for k in range(175):
        v = 0.1 / 150 if k < 150 else 0.0
        for arm in (B, N):
            cell.command(arm, np.array([v, 0.0, 0.0]), np.zeros(3), frame="world")
        cell.step()
        internal.append(cell.diagnostics()["internal_force"])
        sensed.append(float(np.linalg.norm(cell.state(B).wrench[:3])))
    return np.array(internal), np.array(sensed)


def test_a_closed_chain_with_tracking_error_builds_internal_force(cell: PyBulletCell) -> None:
    """The arms have their joint offsets from the start and the hands close on the ledge where
    they are: what squeezes the ledge is the offsets' change along the path (seed 000 Fig. 3),
    held when the ledge stops."""
    with_error, sensed_with_error = transport(cell, {"tracking_error_deg": 0.3})
    none, sensed_none = transport(cell, {})
    exact, _ = transport(cell, {"tracking_error_deg": 0.3, "exact_tracking": 1.0})
    assert with_error.mean() > 1.0 and with_error[-10:].mean() > 1.5  # newtons of it
    assert none.mean() < 0.2 and none[-10:].max() < 0.2  # no error: (almost) none
    assert with_error.mean() > 10 * none.mean()
    # the exact-tracking mode ignores the offsets (what it has is the pinned arms' own split
    # of the ledge's weight drifting as they move)
    assert exact.mean() < 0.5 * with_error.mean()
    # The sensors see it too: the two hands are pulled (or pushed) against each other.
    assert sensed_with_error.mean() == pytest.approx(with_error.mean(), rel=0.15)
    assert sensed_none.mean() < 0.2


@pytest.mark.parametrize("seed", [3, 4])
def test_a_closed_chain_with_tracking_error_starts_without_a_jolt(cell: PyBulletCell,
                                                                   seed: int) -> None:
    """A real arm has its tracking error all the time: it settles and grasps with it, so the
    first cycles after a reset see no step in a closed chain. (The offsets were switched on
    after the tare: at 0.1 deg a jolt of 4-6 N of internal force that both sensors read at
    the start of every practice step; grind.skill's contact guard fired on it in free air.)"""
    cell.reset(Scenario("t", "transport", {"tracking_error_deg": 0.1}), seed)
    internal, sensed = [], []
    for _ in range(25):
        cell.step()
        internal.append(cell.diagnostics()["internal_force"])
        sensed.append(max(float(np.linalg.norm(cell.state(a).wrench[:3])) for a in (B, N)))
    assert max(internal) < 0.05 and max(sensed) < 0.05
    # the error is there all the same: the joints are off their targets by the offsets
    for arm in (B, N):
        offsets = np.linalg.norm(cell._arms[arm].joint_offsets)
        assert offsets > 1e-3
        assert cell.diagnostics()[f"{arm}.tracking_error"] == pytest.approx(offsets, rel=0.05)


def test_a_part_held_by_one_hand_starts_where_that_hand_actually_is(cell: PyBulletCell) -> None:
    """The hand off its target by its tracking error still holds its part as the scene drew
    the grasp (offset, tilt): the part went along with the tool, not the tool off the part."""
    params = {"grasp_offset_mm": 1.0, "grasp_tilt_deg": 1.0}
    cell.reset(Scenario("s", "screw", params), 5)
    drawn = bolt_in_tool(cell)
    cell.reset(Scenario("s", "screw", {**params, "tracking_error_deg": 0.3}), 5)
    assert cell.diagnostics()[f"{B}.tracking_error"] > 1e-3
    assert np.allclose(bolt_in_tool(cell), drawn, atol=1e-6)
    run(cell, 15)
    assert np.allclose(bolt_in_tool(cell), drawn, atol=2e-5)


def trace(cell: PyBulletCell, name: str, seed: int, cycles: int = 20) -> np.ndarray:
    cell.reset(load_scenario(name), seed)
    rows = []
    for k in range(cycles):
        cell.command(B, np.array([0.0, 0.0, 2e-4 * np.sin(k / 3)]), np.zeros(3))
        cell.step()
        rows.append(np.concatenate([cell.state(B).wrench, cell.state(N).wrench]))
    return np.array(rows)


def test_identical_seeds_give_identical_sensor_traces(cell: PyBulletCell) -> None:
    a, b, c = trace(cell, "uncertain", 5), trace(cell, "uncertain", 5), trace(cell, "uncertain", 6)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def measure_after_reset(cell: PyBulletCell, task: str, params: dict[str, float],
                        probe: Callable[[PyBulletCell], float], seed: int = 11,
                        cycles: int = 15) -> float:
    cell.reset(Scenario("probe", task, params), seed)
    run(cell, cycles)
    return probe(cell)


def bolt_in_tool(cell: PyBulletCell) -> np.ndarray:
    pos, rot = cell._grasps[B].part_in_tool()
    return np.concatenate([pos, rot[:, 2]])


def wrench_std(arm: str) -> Callable[[PyBulletCell], float]:
    def probe(cell: PyBulletCell) -> float:
        rows = []
        for _ in range(15):
            cell.step()
            rows.append(cell.state(arm).wrench[:3])
        return float(np.std(rows, axis=0).max())
    return probe


def slips_when_pushed(cell: PyBulletCell) -> float:
    """Push the bolt on the block face (block 12 mm away) and report whether it slipped."""
    for _ in range(140):
        cell.command(B, np.array([0.0, 0.0, 2e-4]), np.zeros(3))
        cell.step()
    return float(not cell.state(B).holding)


def nut_to_bolt_force_ratio(cell: PyBulletCell) -> float:
    for _ in range(130):
        cell.command(B, np.array([0.0, 0.0, 2e-4]), np.zeros(3))
        cell.step()
    return float(-cell.state(N).wrench[2] / cell.state(B).wrench[2])


def friction_along_x(cell: PyBulletCell) -> float:
    """Press the ledge onto the bar, then slide it along +x: the mean x force while sliding."""
    for _ in range(36):  # 21.6 mm down: 20 mm to the bar, then a little into it
        for arm in (B, N):
            cell.command(arm, np.array([0.0, 0.0, 6e-4]), np.zeros(3))
        cell.step()
    fx = []
    for _ in range(40):
        for arm in (B, N):
            cell.command(arm, np.array([4e-4, 0.0, 0.0]), np.zeros(3), frame="world")
        cell.step()
        fx.append(sum((cell.state(a).tool_rotation @ cell.state(a).wrench[:3])[0] for a in (B, N)))
    return float(np.mean(fx[10:]))


def diag(key: str) -> Callable[[PyBulletCell], float]:
    return lambda cell: cell.diagnostics()[key]


def tracking(cell: PyBulletCell) -> float:
    return cell.diagnostics()[f"{B}.tracking_error"] + cell.diagnostics()[f"{N}.tracking_error"]


def raw_fz(arm: str) -> Callable[[PyBulletCell], float]:
    return lambda cell: cell.diagnostics()[f"{arm}.raw_fz"]


def mean_wrench(cell: PyBulletCell) -> float:
    return float(np.abs(cell.state(B).wrench[:3]).max())


def hole_xy(cell: PyBulletCell) -> float:
    d = cell.diagnostics()
    return float(np.hypot(d["hole.x"] - d["scene.hole_x"], d["hole.y"] - d["scene.hole_y"]))


def turned_nut_hand_force(cell: PyBulletCell) -> float:
    """|F| of the still nut-hand after its wrist turned 90 deg about its horizontal axis."""
    for _ in range(45):
        cell.command("nut_hand", np.zeros(3), np.array([0.0, 0.0, np.radians(2.0)]))
        cell.step()
    run(cell, 10)
    return float(np.linalg.norm(cell.state("nut_hand").wrench[:3]))


FACE = {"block_position_error_mm": 12.0}
# parameter -> (task, baseline params, changed params, probe, how the result must differ)
EFFECTS: dict[str, tuple] = {
    "grasp_offset_mm": ("screw", {}, {"grasp_offset_mm": 2.0},
                        lambda c: float(np.linalg.norm(bolt_in_tool(c)[:2])), "larger"),
    "grasp_tilt_deg": ("screw", {}, {"grasp_tilt_deg": 3.0},
                       lambda c: float(np.degrees(np.arccos(-bolt_in_tool(c)[5]))), "larger"),
    "grip_force_n": ("screw", FACE, {**FACE, "grip_force_n": 0.5}, slips_when_pushed, "larger"),
    "grip_friction": ("screw", FACE, {**FACE, "grip_friction": 0.005}, slips_when_pushed,
                      "larger"),
    "tracking_error_deg": ("transport", {}, {"tracking_error_deg": 0.2}, tracking, "larger"),
    "vibration_deg": ("screw", {}, {"vibration_deg": 0.1}, wrench_std(B), "larger"),
    "vibration_hz": ("screw", {"vibration_deg": 0.1}, {"vibration_deg": 0.1, "vibration_hz": 2.0},
                     wrench_std(B), "different"),
    "sensor_noise_n": ("screw", {}, {"sensor_noise_n": 0.2}, wrench_std(B), "larger"),
    "sensor_offset_n": ("screw", {}, {"sensor_offset_n": 0.5}, mean_wrench, "larger"),
    "calibration_diff": ("screw", FACE, {**FACE, "calibration_diff": 0.3}, nut_to_bolt_force_ratio,
                         "larger"),
    "block_position_error_mm": ("screw", {}, {"block_position_error_mm": 3.0}, hole_xy, "larger"),
    "exact_tracking": ("transport", {"tracking_error_deg": 0.2},
                       {"tracking_error_deg": 0.2, "exact_tracking": 1.0}, tracking, "smaller"),
    "gravity_compensation": ("screw", {}, {"gravity_compensation": 0.0}, tracking, "larger"),
    "sensor_gravity_model": ("screw_both", {}, {"sensor_gravity_model": 1.0},
                             turned_nut_hand_force, "smaller"),
    "bolt_start_height_mm": ("screw", {}, {"bolt_start_height_mm": 30.0}, diag("thread.depth"),
                             "smaller"),
    "notch_angle_deg": ("screw", {}, {"notch_angle_deg": 150.0}, diag("thread.turns"), "larger"),
    "bar_friction": ("grind", {"bar_friction": 0.05}, {"bar_friction": 0.6}, friction_along_x,
                     "more negative"),
    "slot_clearance_mm": ("slot", {}, {"slot_clearance_mm": 3.0}, diag("scene.slot_gap"),
                          "larger"),
    "ledge_mass_kg": ("transport", {}, {"ledge_mass_kg": 1.0}, raw_fz(B), "larger"),
    "ledge_start_height_mm": ("grind", {}, {"ledge_start_height_mm": 40.0}, diag("scene.bar_top"),
                              "smaller"),
}


def test_every_parameter_is_covered() -> None:
    assert set(EFFECTS) == set(PARAMS)


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_every_uncertainty_parameter_has_a_visible_effect(cell: PyBulletCell, name: str) -> None:
    task, base, changed, probe, how = EFFECTS[name]
    a = measure_after_reset(cell, task, base, probe)
    b = measure_after_reset(cell, task, changed, probe)
    if how == "larger":
        assert b > a + 0.05 * abs(a) + 1e-9
    elif how == "smaller":
        assert b < a - 1e-9
    elif how == "more negative":
        assert b < a < 0.0 or b < 2 * a - 1e-3
    else:
        assert b != pytest.approx(a, rel=0.05)


def test_a_parameter_a_scene_has_no_use_for_changes_nothing_in_it(cell: PyBulletCell) -> None:
    """PARAM_TASKS (whence the CLI's "the screw scene does not use ..." note) is true: each
    parameter set to another value in a scene it does not list leaves every reading of a
    few cycles bit for bit as it was; and a listed one is a parameter the scene reads."""
    from skilllang.cell.scenario import PARAM_TASKS, RANGES, TASKS, unused_params

    def trace(task: str, params: dict[str, float]) -> list[float]:
        cell.reset(Scenario("p", task, params), 3)
        out: list[float] = []
        for _ in range(5):
            cell.command(B, np.array([0.0, 0.0, 2e-4]), np.zeros(3))
            cell.step()
            out += [float(v) for a in cell.arms for v in cell.state(a).wrench]
        return out

    for task in TASKS:
        unused = [k for k, tasks in PARAM_TASKS.items() if task not in tasks]
        assert unused_params(Scenario("p", task, dict.fromkeys(unused, 0.0))) == unused
        base = trace(task, {})
        for k in unused:
            lo, hi = RANGES[k]
            value = lo + 0.5 * (hi - lo) if lo < hi else hi
            assert trace(task, {k: value}) == base, (task, k)


def test_grasp_opens_recloses_and_slips_when_overloaded(cell: PyBulletCell) -> None:
    cell.reset(Scenario("g", "screw", {}), 2)
    cell.open_gripper(B)
    assert not cell.state(B).holding and not cell.state(B).gripper_closed
    cell.close_gripper(B)  # the bolt is still between the fingers: regrasp at its pose
    assert cell.state(B).holding and cell.state(B).gripper_closed
    run(cell, 5)
    assert cell.diagnostics()[f"{B}.grasp_drift"] < 1e-4
    # A weak grip: pushing the bolt onto the block face makes it slip out of the jaws.
    cell.reset(Scenario("g", "screw", {**FACE, "grip_force_n": 0.5}), 2)
    assert slips_when_pushed(cell) == 1.0
    assert not cell.state(B).holding and cell.state(B).gripper_closed
    # Closing on nothing holds nothing.
    cell.reset(Scenario("g", "screw", {}), 2)
    cell.open_gripper(B)
    run(cell, 30, lambda k: cell.command(B, np.array([0.0, 0.0, -1e-3]), np.zeros(3)))
    cell.close_gripper(B)
    assert not cell.state(B).holding


def test_the_block_and_its_fixture_are_one_body_the_nut_hand_holds(cell: PyBulletCell) -> None:
    """Block and fixture bar are one rigid body (no constraint between them), the hole stays
    where the scene puts it, the nut-hand feels the whole part's weight and can re-grasp it by
    the bar; and with no constraints in series PyBullet's solver converges instead of running
    all its iterations every physics step."""
    c = cell.client
    cell.reset(load_scenario("default"), 1)
    block = cell._scene.parts["block"]
    assert pb.getNumConstraints(physicsClientId=c) == 2  # the two grasps
    mass = BlockGeometry().mass + FIXTURE_MASS  # block and bar
    assert pb.getDynamicsInfo(block, -1, physicsClientId=c)[0] == pytest.approx(mass)
    run(cell, 10)
    d = cell.diagnostics()
    nominal = [d["scene.hole_x"], d["scene.hole_y"], d["scene.hole_z"]]
    assert [d["hole.x"], d["hole.y"], d["hole.z"]] == pytest.approx(nominal, abs=2e-4)
    weight = (gripper_mass(cell, N) + mass) * G
    assert abs(d[f"{N}.raw_fz"]) == pytest.approx(weight, rel=0.05)
    pb.setPhysicsEngineParameter(reportSolverAnalytics=1, physicsClientId=c)
    try:
        used = [island["numIterationsUsed"]
                for island in pb.stepSimulation(physicsClientId=c)]
    finally:
        pb.setPhysicsEngineParameter(reportSolverAnalytics=0, physicsClientId=c)
    assert max(used) < cell.desc.solver_iterations // 2, used
    cell.open_gripper(N)
    assert not cell.state(N).holding
    cell.close_gripper(N)  # the tool centre point is on the bar, inside the part's bounds
    assert cell.state(N).holding


def test_the_grasp_check_agrees_with_the_drift_around_its_limits(cell: PyBulletCell) -> None:
    """The per-cycle check works in plain floats (squared distance, trace); drift() is the
    reference: the same verdict on both sides of the 3 mm and 5 deg limits, and NaN is lost."""
    from skilllang.cell.frames import rot_x, rot_z
    from skilllang.cell.grasp import LOST_ANGLE, LOST_DISTANCE

    cell.reset(Scenario("g", "screw", {}), 2)
    g = cell._grasps[B]
    p, r = cell._arms[B].tool_pose()
    verdicts = set()
    for shift in (0.0, 0.9, 0.99, 1.01, 1.5):
        for turn in (0.0, 0.9, 0.99, 1.01, 1.5):
            tool = (p + r @ np.array([0.0, shift * LOST_DISTANCE, 0.0]),
                    r @ rot_z(0.3) @ rot_x(turn * LOST_ANGLE) @ rot_z(-0.3))
            d, a = g.drift(tool)
            assert g._within_limits(tool) == (d <= LOST_DISTANCE and a <= LOST_ANGLE), (shift, turn)
            verdicts.add(d <= LOST_DISTANCE and a <= LOST_ANGLE)
    assert verdicts == {True, False}
    assert not g._within_limits((p * np.nan, r))


def test_two_arm_scenes_hold_their_ledge(cell: PyBulletCell) -> None:
    for name in ("transport", "grind", "hole_search", "slot"):
        cell.reset(load_scenario(name), 0)
        run(cell, 10)
        assert cell.state(B).holding and cell.state(N).holding, name
        assert "internal_force" in cell.diagnostics()
        assert np.abs(cell.state(B).wrench[:3]).max() < 1.0


def test_grinding_contact_force_and_friction(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("grind"), 0)
    fx = friction_along_x(cell)
    fz = cell.state(B).wrench[2] + cell.state(N).wrench[2]
    assert -40.0 < fz < -1.0  # pressed on the bar (papers: -5 N held, -23 N peak)
    assert fx < -0.2  # the bar's friction opposes the motion along +x


def test_drawing_data_names_every_body(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 0)
    shapes = cell.visual_shapes()
    poses = cell.body_poses()
    names = [s.name for s in shapes]
    assert len(names) == len(set(names))
    assert set(names) == set(poses)
    for arm in (B, N):
        for link in ("base", "link2", "link3", "palm", "finger_left", "finger_right"):
            assert any(n.startswith(f"{arm}/{link}") for n in names), (arm, link)
    assert any(n.startswith("parts/bolt") for n in names)
    assert any(n.startswith("parts/block") for n in names)
    for s in shapes:
        assert s.kind in ("box", "cylinder", "sphere", "mesh")
        assert all(v > 0 for v in s.size)
        assert all(0 <= c <= 255 for c in s.color)
        p = poses[s.name]
        assert p.position.shape == (3,) and np.linalg.norm(p.quaternion) == pytest.approx(1.0)
    # The palm of the bolt-hand is drawn where PyBullet has it.
    a = cell._arms[B]
    palm = pb.getLinkState(a.body, a.sensor_joint, physicsClientId=cell.client)[4]
    name = next(n for n in names if n.startswith(f"{B}/palm"))
    assert np.allclose(poses[name].position, palm, atol=1e-9)


def test_non_finite_physics_becomes_a_visible_nan(cell: PyBulletCell) -> None:
    cell.reset(load_scenario("default"), 0)
    nan = float("nan")
    pb.resetBaseVelocity(cell._scene.parts["bolt"], [nan, nan, nan], [0.0, 0.0, 0.0],
                         physicsClientId=cell.client)
    run(cell, 2)
    assert np.isnan(cell.state(B).wrench).all()
    assert cell.diagnostics()["nonfinite"] == 1.0


def test_bad_requests_give_clear_errors() -> None:
    fresh = PyBulletCell()
    try:
        with pytest.raises(RuntimeError, match="call reset"):
            fresh.step()
        with pytest.raises(RuntimeError, match="call reset"):
            fresh.state(B)
        fresh.reset(load_scenario("default"), 0)
        with pytest.raises(ValueError, match="unknown arm 'left'"):
            fresh.state("left")
        with pytest.raises(ValueError, match="3 values"):
            fresh.command(B, np.zeros(2), np.zeros(3))
        with pytest.raises(ValueError, match="non-finite"):
            fresh.command(B, np.array([np.nan, 0.0, 0.0]), np.zeros(3))
        with pytest.raises(ValueError, match="unknown frame"):
            fresh.command(B, np.zeros(3), np.zeros(3), frame="sensor")
    finally:
        fresh.close()


@pytest.mark.parametrize("task", ["hole_search", "slot"])
def test_an_aligned_ledge_goes_over_the_peg_or_into_the_slot(cell: PyBulletCell, task: str) -> None:
    def lowest_force(error_mm: float) -> float:
        cell.reset(Scenario("h", task, {"block_position_error_mm": error_mm}), 1)
        fz = []
        for _ in range(60):  # 24 mm down: 4 mm past the first contact
            for arm in (B, N):
                cell.command(arm, np.array([0.0, 0.0, 4e-4]), np.zeros(3))
            cell.step()
            fz.append(cell.state(B).wrench[2] + cell.state(N).wrench[2])
        return min(fz)

    assert lowest_force(0.0) > -1.5  # hole over the peg / block into the slot: no contact
    assert lowest_force(5.0) < -3.0  # 5 mm off: the ledge lands on the peg / the walls


def test_the_gui_without_a_display_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(RuntimeError, match="needs a display"):
        PyBulletCell(gui=True)


def test_the_gui_with_no_x_server_at_the_display_is_a_clear_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # a DISPLAY nobody serves: PyBullet printed "cannot connect to X server" and ended the
    # process (exit 1, no word from skilllang)
    from skilllang.cell.pybullet_cell import x_display_reachable

    assert not os.path.exists("/tmp/.X11-unix/X987")
    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(RuntimeError, match="no X server answers at DISPLAY=:987"):
        PyBulletCell(gui=True)
    assert not x_display_reachable("nonsense")


def test_a_display_whose_server_listens_is_reachable() -> None:
    import socket

    from skilllang.cell.pybullet_cell import x_display_reachable

    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        port = server.getsockname()[1]
        if port < 6000:
            pytest.skip("the ephemeral port is under X's 6000")
        assert x_display_reachable(f"127.0.0.1:{port - 6000}.0")
    assert not x_display_reachable(f"127.0.0.1:{port - 6000}")  # closed now


def test_two_cells_in_one_process_do_not_interfere(cell: PyBulletCell) -> None:
    other = PyBulletCell()
    try:
        rows = []
        for c in (cell, other):
            c.reset(load_scenario("uncertain"), 9)
        for _ in range(15):
            for c in (cell, other):
                c.command(B, np.array([0.0, 0.0, 3e-4]), np.array([0.0, 0.0, 0.01]))
                c.step()
            rows.append((cell.state(B).wrench.copy(), other.state(B).wrench.copy()))
        assert all(np.array_equal(a, b) for a, b in rows)
    finally:
        other.close()


def test_the_sensor_reports_one_cycle_late_and_low_passed(cell: PyBulletCell) -> None:
    cell.reset(Scenario("face", "screw", FACE), 5)
    for _ in range(150):  # down onto the block face
        cell.command(B, np.array([0.0, 0.0, 2e-4]), np.zeros(3))
        cell.step()
        if cell.diagnostics()[f"{B}.raw_fz"] < 3.0:  # below the tared weight: contact
            break
    run(cell, 30)
    raw, reported = [], []
    for k in range(12):
        cell.command(B, np.array([0.0, 0.0, 1e-3 if k == 2 else 0.0]), np.zeros(3))
        cell.step()
        raw.append(cell.diagnostics()[f"{B}.raw_fz"])
        reported.append(cell.state(B).wrench[2])
    raw0 = raw[0]
    first = next(k for k, v in enumerate(raw) if v < raw0 - 0.2)  # the push shows in physics
    assert abs(reported[first] - reported[first - 1]) < 0.05  # ... not yet in the reading
    assert reported[first + 1] < reported[first] - 0.05  # one cycle later it does,
    # low-passed: by less than the raw cycle mean moved (first-order filter, 0.01 s)
    assert reported[first] - reported[first + 1] < raw[first - 1] - raw[first]


def test_screw_both_hands_face_each_other_and_a_regrasp_takes_the_nut_not_the_bolt(
        cell: PyBulletCell) -> None:
    # the bolt's tip on the nut's face: the nut-hand's tool centre point, inside the nut, is
    # also within the bolt's capture box
    cell.reset(Scenario("probe", "screw_both", {"bolt_start_height_mm": 0.0}), 0)
    bolt, nut = cell.state(B), cell.state("nut_hand")
    assert bolt.holding and nut.holding
    # the approach axes meet head-on along the thread axis, both tools' N up
    assert float(bolt.tool_rotation[:, 2] @ nut.tool_rotation[:, 2]) == pytest.approx(-1.0,
                                                                                       abs=1e-3)
    assert bolt.tool_rotation[2, 0] == pytest.approx(1.0, abs=1e-3)
    held = cell._grasps["nut_hand"]
    assert held is not None
    nut_body = held.part
    cell.open_gripper("nut_hand")
    cell.step()
    cell.close_gripper("nut_hand")
    run(cell, 10)
    again = cell._grasps["nut_hand"]
    assert again is not None and again.part == nut_body
    assert cell.state("nut_hand").holding


GUI_PROBE = """
import json, pybullet as pb
calls = []
real = pb.configureDebugVisualizer
pb.configureDebugVisualizer = lambda *a, **k: (calls.append([a[0], a[1]]), real(*a, **k))[1]
from skilllang.cell import PyBulletCell, load_scenario
cell = PyBulletCell(gui=True)
cell.reset(load_scenario("default"), 0)
for _ in range(5):
    cell.step()
cam = pb.getDebugVisualizerCamera(physicsClientId=cell.client)
print("PROBE " + json.dumps({"calls": calls, "yaw": cam[8], "pitch": cam[9], "dist": cam[10],
                  "target": list(cam[11]), "gui_flag": pb.COV_ENABLE_GUI}), flush=True)
cell.close()
"""


@pytest.fixture
def x_display() -> Iterator[str]:
    """An X display: the session's if one answers, else a private Xvfb where it is installed."""
    import shutil
    import subprocess
    import time

    from skilllang.cell.pybullet_cell import x_display_reachable

    display = os.environ.get("DISPLAY")
    if display and x_display_reachable(display):
        yield display
        return
    if shutil.which("Xvfb") is None:
        pytest.skip("no X server and no Xvfb: the GUI cannot open here")
    number = next(n for n in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{n}"))
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "1024x768x24"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        while not x_display_reachable(f":{number}") and time.monotonic() < deadline:
            time.sleep(0.1)
        if not x_display_reachable(f":{number}"):
            pytest.skip("Xvfb did not start")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=20)


def test_the_gui_opens_on_the_work_area_without_side_panels(x_display: str) -> None:
    """With a display the GUI really opens (in a process of its own: PyBullet allows one GUI
    per process), looks where the recording's 3D view looks, and hides the example
    browser's side panels, which covered a third of the window."""
    import json
    import subprocess
    import sys

    from skilllang.cell.pybullet_cell import CAMERA

    done = subprocess.run([sys.executable, "-c", GUI_PROBE], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "DISPLAY": x_display})
    assert done.returncode == 0, done.stderr[-2000:]
    # the GUI's own chatter shares stdout
    got = json.loads(next(line[6:] for line in done.stdout.splitlines()
                          if line.startswith("PROBE ")))
    assert [got["gui_flag"], 0] in got["calls"]
    distance, yaw, pitch, target = CAMERA
    assert got["dist"] == pytest.approx(distance, abs=1e-3)
    assert (got["yaw"], got["pitch"]) == pytest.approx((yaw, pitch), abs=1e-3)
    assert got["target"] == pytest.approx(list(target), abs=1e-4)
